//! Target-vehicle speed controllers, one file each: cruise control with downhill speed control
//! (`cc`) and look-ahead cruise control (`lacc`). They drive a [`Truck`] through engine torque and
//! brake force, seeing only the truck's own state and the road map.

pub mod cc;
pub mod lacc;

use serde::{Deserialize, Serialize};

use crate::road::Road;
use crate::vehicle::{Command, Truck};

pub use cc::CruiseControl;
pub use lacc::LookAheadCruiseControl;

/// Which kind of controller drives a truck (ground truth for the classifier, scenario files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    Cc,
    Lacc,
}

impl ControllerKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ControllerKind::Cc => "cc",
            ControllerKind::Lacc => "lacc",
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Set speeds shared by both controllers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetSpeeds {
    /// Cruise set speed v_CC [m/s].
    pub v_cc: f64,
    /// Downhill speed control limit v_DHSC [m/s], above v_CC.
    pub v_dhsc: f64,
}

impl Default for SetSpeeds {
    fn default() -> Self {
        SetSpeeds {
            v_cc: 80.0 / 3.6,
            v_dhsc: 84.0 / 3.6,
        }
    }
}

/// A speed controller of a target truck, called once per control step.
pub trait TargetController: Send {
    fn kind(&self) -> ControllerKind;
    /// The command for the next `dt` seconds given the truck's current state at time `t`.
    fn command(&mut self, truck: &Truck, road: &Road, t: f64, dt: f64) -> Command;
    /// Forget all internal state (integrators, plans).
    fn reset(&mut self);
}

/// Builds a controller of the given kind with default tuning.
pub fn make(kind: ControllerKind, speeds: SetSpeeds) -> Box<dyn TargetController> {
    match kind {
        ControllerKind::Cc => Box::new(CruiseControl::new(speeds)),
        ControllerKind::Lacc => Box::new(LookAheadCruiseControl::new(speeds)),
    }
}
