//! leadpredict: predict the speed of the truck ahead from radar, GPS and a road-slope map, and follow
//! it with a fuel-saving model predictive controller.

pub mod road;
pub mod vehicle;
pub mod control;
pub mod predict;
pub mod follow;
pub mod sensor;
