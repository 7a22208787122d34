//! SUMO plugin (issue 6): trucks in SUMO highway scenarios driven by leadpredict's truck model and
//! controllers, in-process through libsumo (or over TraCI with the `traci` feature).
//!
//! - [`sumo`]: safe wrapper over the C shim (csrc/) around libsumo;
//! - [`route`]: route position and the slope map from the network's 3D lane shapes;
//! - [`config`]: the scenario file (which vTypes are controlled and how);
//! - [`plugin`]: the co-simulation loop and its per-truck results;
//! - [`bench`]: the many-truck benchmark on the long-haul network.

pub mod bench;
pub mod config;
mod ffi;
pub mod plugin;
pub mod route;
pub mod sumo;

pub use route::RouteGeometry;
pub use sumo::{Leader, Sumo, SumoError};
