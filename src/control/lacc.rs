//! Look-ahead cruise control (LACC). Placeholder until the LACC work lands: behaves as CC.

use super::{ControllerKind, CruiseControl, SetSpeeds, TargetController};
use crate::road::Road;
use crate::vehicle::{Command, Truck};

#[derive(Debug, Clone)]
pub struct LookAheadCruiseControl {
    cc: CruiseControl,
}

impl LookAheadCruiseControl {
    pub fn new(speeds: SetSpeeds) -> Self {
        LookAheadCruiseControl {
            cc: CruiseControl::new(speeds),
        }
    }
}

impl TargetController for LookAheadCruiseControl {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Lacc
    }

    fn command(&mut self, truck: &Truck, road: &Road, t: f64, dt: f64) -> Command {
        self.cc.command(truck, road, t, dt)
    }

    fn reset(&mut self) {
        self.cc.reset();
    }
}
