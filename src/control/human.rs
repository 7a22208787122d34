//! A human-like driver: no cruise control, a foot on the pedal.
//!
//! The driver sees the speedometer `reaction_s` late, wants a speed that wanders slowly around
//! v_CC (an Ornstein-Uhlenbeck process with standard deviation `wander_kmh` and correlation time
//! `wander_tau_s`, seeded) and accepts losing speed on climbs (`climb_loss_kmh_per_pct` per
//! percent of grade above 1 %, as drivers do instead of flooring it). The pedal is a
//! proportional-integral foot (pedal position in [0, 1], moved at most `pedal_rate` per second)
//! mapped to a fraction of full-load torque; zero pedal coasts in gear. Above v_DHSC the driver
//! uses the retarder proportionally to the excess speed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;

use super::{ControllerKind, SetSpeeds, TargetController};
use crate::check::{self, FieldError};
use crate::road::Road;
use crate::units::kmh;
use crate::vehicle::{Command, Truck};

/// `[leader.human]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Perception-reaction delay on the speed [s].
    pub reaction_s: f64,
    /// Standard deviation of the wanted speed around v_CC [km/h].
    pub wander_kmh: f64,
    /// Correlation time of the wander [s].
    pub wander_tau_s: f64,
    /// Wanted speed lost per percent of climb above 1 % [km/h].
    pub climb_loss_kmh_per_pct: f64,
    /// Pedal per speed error [1/(m/s)] and its integral [1/m].
    pub kp_pedal: f64,
    pub ki_pedal: f64,
    /// Fastest pedal movement [1/s].
    pub pedal_rate: f64,
    pub seed: u64,
}

impl Default for HumanConfig {
    /// kp 0.6, ki 0.05: with full load giving about 0.27 m/s^2 per unit pedal (40 t), a loop
    /// damping ratio about 0.6 - a driver who settles without hunting.
    fn default() -> Self {
        HumanConfig {
            reaction_s: 1.0,
            wander_kmh: 1.5,
            wander_tau_s: 60.0,
            climb_loss_kmh_per_pct: 2.0,
            kp_pedal: 0.6,
            ki_pedal: 0.05,
            pedal_rate: 0.5,
            seed: 1,
        }
    }
}

impl HumanConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        check::in_range("reaction_s", self.reaction_s, 0.0, 5.0)?;
        check::in_range("wander_kmh", self.wander_kmh, 0.0, 10.0)?;
        check::in_range("wander_tau_s", self.wander_tau_s, 1.0, 3600.0)?;
        check::in_range(
            "climb_loss_kmh_per_pct",
            self.climb_loss_kmh_per_pct,
            0.0,
            10.0,
        )?;
        check::in_range("kp_pedal", self.kp_pedal, 0.0, 10.0)?;
        check::in_range("ki_pedal", self.ki_pedal, 0.0, 10.0)?;
        check::in_range("pedal_rate", self.pedal_rate, 0.01, 100.0)?;
        Ok(())
    }
}

#[derive(Debug, Clone)]
pub struct HumanDriver {
    pub speeds: SetSpeeds,
    pub config: HumanConfig,
    rng: ChaCha8Rng,
    /// Speeds seen, oldest first, one per call (the delay line).
    seen: std::collections::VecDeque<f64>,
    wander: f64,
    pedal: f64,
    pedal_i: f64,
}

impl HumanDriver {
    pub fn new(speeds: SetSpeeds, config: HumanConfig) -> Self {
        HumanDriver {
            speeds,
            config,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            seen: Default::default(),
            wander: 0.0,
            pedal: 0.0,
            pedal_i: f64::NAN,
        }
    }

    /// The speed the driver wants on grade `grade` (before the wander).
    pub fn wanted_speed(&self, grade: f64) -> f64 {
        let climb_pct = (100.0 * grade - 1.0).max(0.0);
        self.speeds.v_cc - kmh(self.config.climb_loss_kmh_per_pct * climb_pct)
    }
}

impl TargetController for HumanDriver {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Cc
    }

    fn name(&self) -> &'static str {
        "human"
    }

    fn command(&mut self, truck: &Truck, road: &Road, _t: f64, dt: f64) -> Command {
        let c = self.config;
        let delay = (c.reaction_s / dt).round() as usize;
        self.seen.push_back(truck.v);
        while self.seen.len() > delay + 1 {
            self.seen.pop_front();
        }
        let v_seen = self.seen[0];
        let n: f64 = StandardNormal.sample(&mut self.rng);
        let sigma = kmh(c.wander_kmh);
        self.wander +=
            -self.wander / c.wander_tau_s * dt + sigma * (2.0 * dt / c.wander_tau_s).sqrt() * n;
        let v_ref = (self.wanted_speed(road.grade(truck.s)) + self.wander).min(self.speeds.v_dhsc);
        let full = truck.k_e() * truck.max_torque();
        if self.pedal_i.is_nan() {
            // Start holding the pedal that keeps the current speed on the current grade.
            let need = truck.params.resistance_on(truck.v, road.slope(truck.s));
            self.pedal_i = (need / full).clamp(0.0, 1.0);
            self.pedal = self.pedal_i;
        }
        let e = v_ref - v_seen;
        self.pedal_i = (self.pedal_i + c.ki_pedal * e * dt).clamp(0.0, 1.0);
        let want = (self.pedal_i + c.kp_pedal * e).clamp(0.0, 1.0);
        let step = c.pedal_rate * dt;
        self.pedal += (want - self.pedal).clamp(-step, step);
        let over = v_seen - self.speeds.v_dhsc;
        if over > 0.0 {
            self.pedal = 0.0;
            self.pedal_i = 0.0;
            return Command {
                engine_torque_nm: f64::NEG_INFINITY,
                brake_force_n: truck.params.m_tot(truck.gear) * 0.5 * over,
            };
        }
        if self.pedal <= 0.0 {
            Command::coast()
        } else {
            Command {
                engine_torque_nm: self.pedal * truck.max_torque(),
                brake_force_n: 0.0,
            }
        }
    }

    fn reset(&mut self) {
        self.seen.clear();
        self.wander = 0.0;
        self.pedal = 0.0;
        self.pedal_i = f64::NAN;
        self.rng = ChaCha8Rng::seed_from_u64(self.config.seed);
    }
}
