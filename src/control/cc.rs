//! Cruise control with downhill speed control (CC+DHSC), section 3.3 of the thesis.
//!
//! Two saturated high-gain PI loops: the engine loop holds v_CC with traction force in
//! [0, full load]; when it asks for less than zero the truck coasts in gear (drag torque, fuel cut).
//! Above v_DHSC the brake loop applies retarder and service brake. Between v_CC and v_DHSC the
//! truck coasts. The high gains with saturation give the bang-bang-like torque of Figure 3.5.

use super::{ControllerKind, SetSpeeds, TargetController};
use crate::road::Road;
use crate::vehicle::{Command, Truck};

#[derive(Debug, Clone)]
pub struct CruiseControl {
    pub speeds: SetSpeeds,
    /// Engine loop gains: traction force per speed error [N/(m/s)] and its integral [N/m].
    pub kp_drive: f64,
    pub ki_drive: f64,
    /// Brake loop gains.
    pub kp_brake: f64,
    pub ki_brake: f64,
    drive_integral: f64,
    brake_integral: f64,
}

impl CruiseControl {
    pub fn new(speeds: SetSpeeds) -> Self {
        CruiseControl {
            speeds,
            kp_drive: 40_000.0,
            ki_drive: 4_000.0,
            kp_brake: 40_000.0,
            ki_brake: 4_000.0,
            drive_integral: 0.0,
            brake_integral: 0.0,
        }
    }

    /// Traction force request of the engine loop towards `v_ref`, updating its integrator
    /// (anti-windup: the integral stays within the force range). Shared with LACC.
    pub fn drive_force(&mut self, truck: &Truck, v_ref: f64, dt: f64) -> f64 {
        let f_max = truck.k_e() * truck.max_torque();
        let e = v_ref - truck.v;
        let candidate = self.drive_integral + self.ki_drive * e * dt;
        self.drive_integral = candidate.clamp(0.0, f_max);
        self.kp_drive * e + self.drive_integral
    }

    /// Brake force request of the DHSC loop towards `v_limit` (>= 0).
    pub fn brake_force(&mut self, truck: &Truck, v_limit: f64, dt: f64) -> f64 {
        let e = truck.v - v_limit;
        if e < -0.5 {
            self.brake_integral = 0.0;
            return 0.0;
        }
        let f_max = truck.params.max_brake_force(truck.v);
        self.brake_integral = (self.brake_integral + self.ki_brake * e * dt).clamp(0.0, f_max);
        (self.kp_brake * e + self.brake_integral).clamp(0.0, f_max)
    }

    /// Turns a traction force and a brake force into an engine command for the current gear.
    pub fn to_command(truck: &Truck, traction: f64, brake: f64) -> Command {
        if traction <= 0.0 || brake > 0.0 {
            Command {
                engine_torque_nm: f64::NEG_INFINITY,
                brake_force_n: brake,
            }
        } else {
            Command {
                engine_torque_nm: traction / truck.k_e(),
                brake_force_n: 0.0,
            }
        }
    }
}

impl TargetController for CruiseControl {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Cc
    }

    fn command(&mut self, truck: &Truck, _road: &Road, _t: f64, dt: f64) -> Command {
        let traction = self.drive_force(truck, self.speeds.v_cc, dt);
        let brake = self.brake_force(truck, self.speeds.v_dhsc, dt);
        Self::to_command(truck, traction, brake)
    }

    fn reset(&mut self) {
        self.drive_integral = 0.0;
        self.brake_integral = 0.0;
    }
}
