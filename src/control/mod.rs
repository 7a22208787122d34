//! Target-vehicle speed controllers, one file each: our cruise control with downhill speed
//! control (`cc`) and look-ahead cruise control (`lacc`), and a zoo of other makers' designs for
//! validating the predictors on trucks they were not built for: PI cruise control with PI
//! downhill control (`pi_cc`), dynamic-programming eco-driving (`eco_dp`) and a human driver
//! (`human`). They drive a [`Truck`] through engine torque and brake force, seeing only the
//! truck's own state and the road map.

pub mod cc;
pub mod eco_dp;
pub mod human;
pub mod lacc;
pub mod pi_cc;

use serde::{Deserialize, Serialize};

use crate::road::Road;
use crate::vehicle::{Command, Truck};

pub use cc::CruiseControl;
pub use eco_dp::{EcoConfig, EcoDpControl};
pub use human::{HumanConfig, HumanDriver};
pub use lacc::{LaccConfig, LookAheadCruiseControl};
pub use pi_cc::{PiConfig, PiCruiseControl};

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

impl SetSpeeds {
    /// A cruise speed `v_cc` with the default downhill margin above it (4 km/h), at most
    /// `v_max` (and never below `v_cc`): the speeds a follower that knows only its own set
    /// and top speeds gives its truck prior (the FMU, the Python follower).
    pub fn from_cruise(v_cc: f64, v_max: f64) -> SetSpeeds {
        let d = SetSpeeds::default();
        SetSpeeds {
            v_cc,
            v_dhsc: (v_cc + (d.v_dhsc - d.v_cc)).min(v_max).max(v_cc),
        }
    }
}

/// A speed controller of a target truck, called once per control step.
pub trait TargetController: Send {
    /// The family (reactive `cc` or map-reading `lacc`): the classifier's ground truth.
    fn kind(&self) -> ControllerKind;
    /// The design ([`LeaderModel`] name).
    fn name(&self) -> &'static str {
        self.kind().as_str()
    }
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

/// Every leader design a scenario can name in `[leader] controller`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LeaderModel {
    Cc,
    Lacc,
    /// PI cruise control + PI downhill control ([`PiCruiseControl`]).
    Pi,
    /// Dynamic-programming eco-driving ([`EcoDpControl`]).
    Eco,
    /// Human driver ([`HumanDriver`]).
    Human,
}

impl LeaderModel {
    pub const ALL: [LeaderModel; 5] = [
        LeaderModel::Cc,
        LeaderModel::Lacc,
        LeaderModel::Pi,
        LeaderModel::Eco,
        LeaderModel::Human,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            LeaderModel::Cc => "cc",
            LeaderModel::Lacc => "lacc",
            LeaderModel::Pi => "pi",
            LeaderModel::Eco => "eco",
            LeaderModel::Human => "human",
        }
    }
}

impl From<ControllerKind> for LeaderModel {
    fn from(k: ControllerKind) -> Self {
        match k {
            ControllerKind::Cc => LeaderModel::Cc,
            ControllerKind::Lacc => LeaderModel::Lacc,
        }
    }
}

/// The zoo designs' parameters (`[leader.pi]`, `[leader.eco]`, `[leader.human]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeaderTuning {
    pub pi: PiConfig,
    pub eco: EcoConfig,
    pub human: HumanConfig,
}

/// Builds a leader of design `model` with `tuning` (our own designs take their default tuning).
pub fn make_leader(
    model: LeaderModel,
    speeds: SetSpeeds,
    tuning: &LeaderTuning,
) -> Box<dyn TargetController> {
    match model {
        LeaderModel::Cc => make(ControllerKind::Cc, speeds),
        LeaderModel::Lacc => make(ControllerKind::Lacc, speeds),
        LeaderModel::Pi => Box::new(PiCruiseControl::new(speeds, tuning.pi)),
        LeaderModel::Eco => Box::new(EcoDpControl::new(speeds, tuning.eco)),
        LeaderModel::Human => Box::new(HumanDriver::new(speeds, tuning.human)),
    }
}

#[cfg(test)]
mod tests {
    use super::SetSpeeds;

    #[test]
    fn a_cruise_speed_gets_the_default_downhill_margin_up_to_the_top_speed() {
        let d = SetSpeeds::default();
        let s = SetSpeeds::from_cruise(d.v_cc, 25.0);
        assert_eq!(s.v_cc, d.v_cc);
        assert!((s.v_dhsc - d.v_dhsc).abs() < 1e-12, "{s:?}");
        // At 88 km/h the 4 km/h margin would pass a 90 km/h top speed: capped there.
        let s = SetSpeeds::from_cruise(88.0 / 3.6, 25.0);
        assert_eq!(s.v_dhsc, 25.0);
        // A top speed below the cruise speed never puts the cap below it.
        let s = SetSpeeds::from_cruise(24.0, 23.0);
        assert_eq!(s.v_dhsc, 24.0);
    }
}
