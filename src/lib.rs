//! leadpredict: predict the speed of the truck ahead from radar, GPS and a road-slope map, and follow
//! it with a fuel-saving model predictive controller.

pub mod control;
pub mod follow;
pub mod predict;
pub mod report;
pub mod road;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod simulate;
pub mod sysid;
pub mod vehicle;
pub mod mpc;
pub mod evaluate;
pub mod study;
pub mod compare;
pub mod sweep;
