//! SUMO plugin (issue 6): trucks in SUMO highway scenarios driven by leadpredict's truck model and
//! controllers, in-process through libsumo (or over TraCI with the `traci` feature).

mod ffi;
pub mod sumo;

pub use sumo::{Leader, Sumo, SumoError};
pub mod route;

pub use route::RouteGeometry;
