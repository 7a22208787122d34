//! SUMO plugin (issue 6): trucks in SUMO highway scenarios driven by leadpredict's truck model and
//! controllers, in-process through libsumo (or over TraCI with the `traci` feature).
//!
//! - [`sumo`]: safe wrapper over the C shim (csrc/) around libsumo;
//! - [`route`]: route position and the slope map from the network's 3D lane shapes;
//! - [`config`]: the scenario file (which vTypes are controlled and how);
//! - [`sumo_files`]: what is read from SUMO's XML files directly (end time, vType masses);
//! - [`runner`]: the co-simulation loop, cut into its steps;
//! - [`controlled`]: one leadpredict-driven truck (model, controller behind the core's safety
//!   layer, sensors) and what it reads from SUMO;
//! - [`summary`]: per-truck results, timing and their files;
//! - [`plugin`]: the public names of the three at their old path;
//! - [`bench`]: the many-truck benchmark on the long-haul network;
//! - [`paired`]: two scenario files on the same seeds, the saving with its interval;
//! - [`brake_rule`]: issue 12's 1.3x brake-energy rule against each follower's own leader;
//! - [`solve_phase`]: the schedule of the MPC followers' solve phases;
//! - [`overtake`]: lane changes of the controlled trucks (SUMO's lane-change model, our speed).

pub mod bench;
pub mod brake_rule;
pub mod config;
mod controlled;
mod ffi;
pub mod overtake;
pub mod paired;
pub mod plugin;
pub mod route;
pub mod runner;
pub mod solve_phase;
pub mod summary;
pub mod sumo;
pub mod sumo_files;

pub use controlled::Brain;
pub use route::RouteGeometry;
pub use sumo::{Leader, Sumo, SumoError};
