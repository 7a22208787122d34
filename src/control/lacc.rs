//! Look-ahead cruise control (LACC): cruise control that reads the road map ahead.
//!
//! The thesis (section 2.4, Figure 2.1) describes what an LACC does, not how: it "stops injecting
//! fuel already before the downhill to reduce speed", lets the potential energy of the downhill
//! bring the truck back above the set speed so that v_DHSC is reached later or not at all, may
//! accelerate before an uphill to keep a higher average speed over it, and keeps the average
//! speed close to v_CC (section 5.3.4). Figure 5.11 shows the resulting speed profile: coasting
//! starts before the downhill, the speed dips where the downhill becomes steep enough to
//! accelerate the truck and peaks, below v_DHSC, where it stops being steep enough.
//!
//! This controller implements that description as a rule set decided by look-ahead simulation.
//! Once per `replan_s` it predicts, with the truck's own model (3.11) integrated in distance steps
//! of `plan_ds_m` over the next `preview_m` of the road map, three futures:
//!
//! 1. **CC**: keep cruising at v_CC (DHSC braking above v_DHSC), as [`CruiseControl`] would.
//! 2. **coast now**: cut fuel now and coast in gear (the engine only holds the floor speed
//!    `v_CC - max_dip`, Figure 2.1's v_MIN) until the downhill has lifted the speed above v_CC and
//!    it has fallen back to v_CC; then cruise again.
//! 3. **coast later**: cruise for one more re-planning period, then coast as in 2.
//!
//! Rules (state machine with modes [`LaccMode`]):
//! - *Cruise → Coast* when all of these hold:
//!   - CC would brake ahead (the downhill would push it past v_DHSC);
//!   - coasting now lifts the speed back above v_CC on the downhill with no uphill before it;
//!   - either coasting now keeps the peak below the target `v_DHSC - peak_margin` with the whole
//!     coast phase in view (braking avoided, Figure 5.11), or braking cannot be avoided but the
//!     coast needs no engine before the peak and dips at most `max_dip_braking` (a long descent:
//!     coasting still delays v_DHSC and shortens the braking, Figure 2.1);
//!   - coasting later would overshoot the peak target, so this is the last moment to start. The
//!     latest start makes the dip no deeper than needed, which keeps the average speed close to
//!     v_CC.
//! - *Coast → Cruise* when none of these holds any more: the truck is above v_CC; the coast still
//!   pays as above; the downhill ahead still brings the speed above v_CC with neither engine nor
//!   uphill first. Then the downhill is over (or an uphill comes first) and CC resumes.
//! - *Cruise → Boost* (pre-acceleration, section 2.4 and Figure 5.12) when CC ahead would lose
//!   more than `uphill_drop` on an uphill at full load starting within `boost_lead_m`, and raising
//!   the reference to `v_CC + boost` until then would not make it brake. *Boost → Cruise* once the
//!   predicted drop is behind the truck.
//! - In every mode the DHSC loop brakes above v_DHSC as a safety net, and the engine loop of
//!   [`CruiseControl`] tracks the mode's reference (v_CC, the floor speed, or v_CC + boost).
//!
//! The look-ahead model uses the truck's parameters: resistance, engine drag in the gear the
//! shift strategy would pick, full-load traction over all gears and the equivalent inertia (3.5).
//! Each re-plan costs at most four runs of `preview_m / plan_ds_m` (150) steps.
//!
//! The controller sees only its own truck (parameters and state) and the road map.

use super::{ControllerKind, CruiseControl, SetSpeeds, TargetController};
use crate::road::{Road, Slope};
use crate::vehicle::{Command, Truck, TruckParams};

const KMH: f64 = 1.0 / 3.6;

/// Tuning of the look-ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaccConfig {
    /// How far ahead the road map is read [m].
    pub preview_m: f64,
    /// Distance step of the look-ahead simulation [m].
    pub plan_ds_m: f64,
    /// Time between two re-plans [s].
    pub replan_s: f64,
    /// Deepest speed dip allowed below v_CC while coasting before a downhill [m/s].
    pub max_dip: f64,
    /// Deepest dip allowed when the downhill needs braking anyway [m/s]: coasting there only
    /// shortens the braking, so a shallow dip keeps the trip time.
    pub max_dip_braking: f64,
    /// Coasting aims for a peak this far below v_DHSC [m/s].
    pub peak_margin: f64,
    /// Pre-acceleration above v_CC before an uphill [m/s] (0 disables it).
    pub boost: f64,
    /// An uphill drop below v_CC larger than this triggers pre-acceleration [m/s].
    pub uphill_drop: f64,
    /// Pre-acceleration starts at most this far before the uphill drop begins [m].
    pub boost_lead_m: f64,
}

impl Default for LaccConfig {
    fn default() -> Self {
        LaccConfig {
            preview_m: 3000.0,
            plan_ds_m: 20.0,
            replan_s: 1.0,
            max_dip: 16.0 * KMH,
            max_dip_braking: 13.0 * KMH,
            peak_margin: 1.0 * KMH,
            boost: 3.0 * KMH,
            uphill_drop: 3.0 * KMH,
            boost_lead_m: 800.0,
        }
    }
}

/// What the LACC is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaccMode {
    /// Holding v_CC like CC.
    Cruise,
    /// Fuel cut before and through a downhill.
    Coast,
    /// Pre-accelerating before an uphill.
    Boost,
}

#[derive(Debug, Clone)]
pub struct LookAheadCruiseControl {
    pub speeds: SetSpeeds,
    pub config: LaccConfig,
    cc: CruiseControl,
    mode: LaccMode,
    next_plan_t: f64,
    /// The look-ahead model's forces of the truck last planned for.
    table: Option<PlanTable>,
}

impl LookAheadCruiseControl {
    pub fn new(speeds: SetSpeeds) -> Self {
        Self::with_config(speeds, LaccConfig::default())
    }

    pub fn with_config(speeds: SetSpeeds, config: LaccConfig) -> Self {
        LookAheadCruiseControl {
            speeds,
            config,
            cc: CruiseControl::new(speeds),
            mode: LaccMode::Cruise,
            next_plan_t: f64::NEG_INFINITY,
            table: None,
        }
    }

    /// The controller with its look-ahead model built for `params` ahead of its first re-plan
    /// (a copy made for many short simulations does not build it again).
    pub fn for_truck(mut self, params: &TruckParams) -> Self {
        self.table = Some(PlanTable::of(params));
        self
    }

    /// The current mode (for logs).
    pub fn mode(&self) -> LaccMode {
        self.mode
    }

    fn floor_speed(&self) -> f64 {
        (self.speeds.v_cc - self.config.max_dip).max(1.0)
    }

    fn peak_target(&self) -> f64 {
        self.speeds.v_dhsc - self.config.peak_margin
    }

    /// Decides the mode from the three predicted futures.
    fn replan(&mut self, truck: &Truck, road: &Road) {
        let sp = self.speeds;
        let cfg = self.config;
        if !self.table.as_ref().is_some_and(|t| t.is_for(&truck.params)) {
            self.table = Some(PlanTable::of(&truck.params));
        }
        let model = Lookahead::new(
            &truck.params,
            self.table.as_ref().expect("built above"),
            road,
            truck.s,
            cfg.plan_ds_m,
            (cfg.preview_m / cfg.plan_ds_m).ceil() as usize,
            sp,
        );
        let floor = self.floor_speed();
        let delay_m = truck.v * cfg.replan_s;
        let cc = model.run(
            truck.v,
            Policy::Cruise {
                v_ref: sp.v_cc,
                until_m: f64::INFINITY,
            },
        );
        // The coast futures matter only where CC would brake ahead or the truck is coasting:
        // elsewhere (most re-plans) they are not run, which changes no decision.
        if cc.brake_j <= 0.0 && self.mode != LaccMode::Coast {
            self.mode = if self.boost_needed(&model, truck, &cc) {
                LaccMode::Boost
            } else {
                LaccMode::Cruise
            };
            return;
        }
        let coast_now = model.run(
            truck.v,
            Policy::Coast {
                after_m: 0.0,
                floor,
            },
        );
        let coast_pays = cc.brake_j > 0.0 && self.coast_pays(&coast_now);
        self.mode = match self.mode {
            // Once coasting, keep coasting while the downhill ahead still brings the speed back
            // above v_CC without an uphill first and without the engine (CC might no longer brake
            // from the lower speed, but pulling with the engine now would only raise the peak),
            // or while the plan still pays (holding the floor speed briefly to avoid braking).
            LaccMode::Coast
                if truck.v > sp.v_cc
                    || coast_pays
                    || (coast_now.rises_above_cc
                        && !coast_now.climb_before_peak
                        && !coast_now.engine_before_peak) =>
            {
                LaccMode::Coast
            }
            _ => {
                let coast_later = model.run(
                    truck.v,
                    Policy::Coast {
                        after_m: delay_m,
                        floor,
                    },
                );
                let last_moment = coast_later.peak > self.peak_target();
                if coast_pays && last_moment {
                    LaccMode::Coast
                } else if self.boost_needed(&model, truck, &cc) {
                    LaccMode::Boost
                } else {
                    LaccMode::Cruise
                }
            }
        };
    }

    /// Whether coasting from here is worth it: the downhill lifts the speed above v_CC without
    /// an uphill before it, and either coasting keeps the peak below the target with the whole
    /// coast phase in view (no braking), or braking cannot be avoided but the coast needs no
    /// engine and only a shallow dip (it shortens the braking).
    fn coast_pays(&self, coast_now: &Outcome) -> bool {
        let cfg = self.config;
        let no_braking = coast_now.peak <= self.peak_target() && coast_now.coast_ended;
        let less_braking = !coast_now.engine_before_peak
            && coast_now.min_before_peak >= self.speeds.v_cc - cfg.max_dip_braking;
        coast_now.rises_above_cc && !coast_now.climb_before_peak && (no_braking || less_braking)
    }

    /// Pre-acceleration rule: a large uphill drop of the CC future starts soon and boosting until
    /// then adds no braking.
    fn boost_needed(&self, model: &Lookahead, truck: &Truck, cc: &Outcome) -> bool {
        let cfg = self.config;
        if cfg.boost <= 0.0 {
            return false;
        }
        let Some(drop_at) = cc.drop_start_m else {
            return false;
        };
        if cc.min_v > self.speeds.v_cc - cfg.uphill_drop || drop_at > cfg.boost_lead_m {
            return false;
        }
        let boosted = model.run(
            truck.v,
            Policy::Cruise {
                v_ref: self.speeds.v_cc + cfg.boost,
                until_m: drop_at,
            },
        );
        boosted.brake_j <= cc.brake_j
    }
}

/// A policy for the look-ahead simulation.
#[derive(Debug, Clone, Copy)]
enum Policy {
    /// Engine holds `v_ref` for the first `until_m` metres, then v_CC.
    Cruise { v_ref: f64, until_m: f64 },
    /// Cruise at v_CC for `after_m`, then coast (engine holds `floor` only) until the speed has been
    /// above v_CC and fallen back to it, then cruise at v_CC.
    Coast { after_m: f64, floor: f64 },
}

/// Summary of one predicted future.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    /// Energy the DHSC brakes would dissipate [J].
    brake_j: f64,
    /// Highest speed [m/s].
    peak: f64,
    /// Whether the engine had to pull (coast policy) before the peak.
    engine_before_peak: bool,
    /// Whether the speed goes above v_CC during a coast phase.
    rises_above_cc: bool,
    /// Lowest speed [m/s].
    min_v: f64,
    /// Lowest speed before the peak [m/s].
    min_before_peak: f64,
    /// Whether the engine runs at full load and still loses speed (an uphill) before the peak.
    climb_before_peak: bool,
    /// Whether the coast phase ended inside the preview (the downhill is fully seen).
    coast_ended: bool,
    /// Distance ahead where the engine first runs at full load and still loses speed [m].
    drop_start_m: Option<f64>,
}

/// Speed step of the look-ahead model's force tables [m/s] and their last speed (beyond the
/// EU limiter and any downhill cap).
const PLAN_TABLE_DV: f64 = 0.05;
const PLAN_TABLE_MAX_V: f64 = 40.0;

/// The speed-dependent part of the look-ahead model, tabulated per truck: in the gear the shift
/// strategy would pick, the equivalent inertia and the engine's drag force, and the full-load
/// traction over all gears. Why: evaluated at every step of every look-ahead run, these were
/// two thirds of the controller's cost (a dozen torque-curve lookups per step), and the truck
/// prior simulates this controller over the MPC's whole horizon. Linear interpolation at 0.05
/// m/s is exact within a gear and smooths a gear change over one step.
#[derive(Debug, Clone)]
struct PlanTable {
    /// Mass, drag area, rolling resistance and final drive of the truck it was built for.
    key: [f64; 4],
    m_tot: Vec<f64>,
    coast_force: Vec<f64>,
    full_force: Vec<f64>,
}

impl PlanTable {
    fn key_of(p: &TruckParams) -> [f64; 4] {
        [p.mass_kg, p.cd_a_m2, p.c_r, p.final_drive]
    }

    fn of(p: &TruckParams) -> PlanTable {
        let n = (PLAN_TABLE_MAX_V / PLAN_TABLE_DV).round() as usize + 1;
        let v = |i: usize| i as f64 * PLAN_TABLE_DV;
        let gear = |i: usize| p.shift.initial_gear(p, v(i));
        PlanTable {
            key: Self::key_of(p),
            m_tot: (0..n).map(|i| p.m_tot(gear(i))).collect(),
            coast_force: (0..n)
                .map(|i| p.k_e(gear(i)) * p.coast_torque(v(i), gear(i)))
                .collect(),
            full_force: (0..n).map(|i| p.max_traction_force(v(i))).collect(),
        }
    }

    fn is_for(&self, p: &TruckParams) -> bool {
        self.key == Self::key_of(p)
    }

    /// Equivalent inertia [kg], coast force and full-load force [N] at speed `v`.
    fn at(&self, v: f64) -> (f64, f64, f64) {
        let x = (v.max(0.0) / PLAN_TABLE_DV).min((self.m_tot.len() - 1) as f64);
        let i = (x as usize).min(self.m_tot.len() - 2);
        let w = x - i as f64;
        let lerp = |t: &[f64]| t[i] + w * (t[i + 1] - t[i]);
        (
            lerp(&self.m_tot),
            lerp(&self.coast_force),
            lerp(&self.full_force),
        )
    }
}

/// The truck's own model (3.11) integrated over distance for the look-ahead.
struct Lookahead<'a> {
    params: &'a TruckParams,
    table: &'a PlanTable,
    /// The road at the middle of each step from where the plan starts (every future of a
    /// re-plan starts there).
    slopes: Vec<Slope>,
    ds: f64,
    v_cc: f64,
    v_dhsc: f64,
}

impl<'a> Lookahead<'a> {
    #[allow(clippy::too_many_arguments)]
    fn new(
        params: &'a TruckParams,
        table: &'a PlanTable,
        road: &Road,
        s0: f64,
        ds: f64,
        steps: usize,
        speeds: SetSpeeds,
    ) -> Self {
        Lookahead {
            params,
            table,
            slopes: road.slopes_along((0..steps).map(|k| s0 + k as f64 * ds + 0.5 * ds)),
            ds,
            v_cc: speeds.v_cc,
            v_dhsc: speeds.v_dhsc,
        }
    }
}

/// How far above v_CC the coasting truck must get before the downhill counts as having lifted it
/// [m/s].
const LIFT_MARGIN: f64 = 0.1;

impl Lookahead<'_> {
    /// Integrates v over distance with constant acceleration per step (v'^2 = v^2 + 2 a ds, exact
    /// for constant force over the step), the engine holding the policy's reference when it can,
    /// coasting in gear otherwise, and the DHSC brakes holding v_DHSC.
    fn run(&self, v0: f64, policy: Policy) -> Outcome {
        let p = self.params;
        let mut v = v0.max(0.5);
        let mut out = Outcome {
            brake_j: 0.0,
            peak: v,
            engine_before_peak: false,
            rises_above_cc: false,
            min_v: v,
            min_before_peak: v,
            coast_ended: false,
            climb_before_peak: false,
            drop_start_m: None,
        };
        let mut engine_since_peak = false;
        let mut climb_since_peak = false;
        let mut coasting_done = false;
        let mut risen = false;
        for (k, &slope) in self.slopes.iter().enumerate() {
            let x = k as f64 * self.ds;
            let v_ref = match policy {
                Policy::Cruise { v_ref, until_m } if x < until_m => v_ref,
                Policy::Cruise { .. } => self.v_cc,
                Policy::Coast { after_m, floor } => {
                    if x < after_m || coasting_done {
                        self.v_cc
                    } else {
                        // "Lifted above v_CC" needs a clear rise: CC holds a truck a few cm/s
                        // above v_CC on gentle downhills, and a coast starting there has not
                        // been lifted yet.
                        if v > self.v_cc + LIFT_MARGIN {
                            risen = true;
                        } else if risen {
                            coasting_done = true;
                        }
                        if coasting_done {
                            self.v_cc
                        } else {
                            floor
                        }
                    }
                }
            };
            let (m, coast_force, full_force) = self.table.at(v);
            let resistance = p.resistance_on(v, slope);
            let a_coast = (coast_force - resistance) / m;
            let a_full = (full_force - resistance) / m;
            let advance = |a: f64| (v * v + 2.0 * a * self.ds).max(0.25).sqrt();
            let mut engine = false;
            let mut climbing = false;
            let mut v_next = if v < v_ref - 1e-6 || (v <= v_ref + 1e-6 && a_coast < 0.0) {
                engine = true;
                if a_full < 0.0 {
                    climbing = true;
                    out.drop_start_m.get_or_insert(x);
                }
                advance(a_full).min(v_ref.max(v))
            } else {
                let next = advance(a_coast);
                if a_coast < 0.0 {
                    // The engine catches the truck at the reference.
                    next.max(v_ref)
                } else {
                    next
                }
            };
            if v_next > self.v_dhsc {
                out.brake_j += 0.5 * m * (v_next * v_next - self.v_dhsc * self.v_dhsc);
                v_next = self.v_dhsc;
            }
            if matches!(policy, Policy::Coast { .. }) && !coasting_done {
                let coasting = x >= policy_after(policy);
                engine_since_peak |= engine && coasting;
                climb_since_peak |= climbing && coasting;
                if v_next > out.peak {
                    out.peak = v_next;
                    out.engine_before_peak |= engine_since_peak;
                    out.climb_before_peak |= climb_since_peak;
                    climb_since_peak = false;
                    out.min_before_peak = out.min_v;
                    engine_since_peak = false;
                    out.rises_above_cc |= v_next > self.v_cc;
                }
            } else {
                out.peak = out.peak.max(v_next);
            }
            out.min_v = out.min_v.min(v_next);
            v = v_next;
        }
        out.coast_ended = coasting_done;
        out
    }
}

fn policy_after(policy: Policy) -> f64 {
    match policy {
        Policy::Coast { after_m, .. } => after_m,
        Policy::Cruise { .. } => 0.0,
    }
}

impl TargetController for LookAheadCruiseControl {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Lacc
    }

    fn command(&mut self, truck: &Truck, road: &Road, t: f64, dt: f64) -> Command {
        if t >= self.next_plan_t {
            self.replan(truck, road);
            self.next_plan_t = t + self.config.replan_s - 1e-9;
        }
        let v_ref = match self.mode {
            LaccMode::Cruise => self.speeds.v_cc,
            LaccMode::Coast => self.floor_speed(),
            LaccMode::Boost => self.speeds.v_cc + self.config.boost,
        };
        let traction = self.cc.drive_force(truck, v_ref, dt);
        let brake = self.cc.brake_force(truck, self.speeds.v_dhsc, dt);
        CruiseControl::to_command(truck, traction, brake)
    }

    fn reset(&mut self) {
        self.cc.reset();
        self.mode = LaccMode::Cruise;
        self.next_plan_t = f64::NEG_INFINITY;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::RoadBuilder;
    use crate::vehicle::presets;

    fn model<'a>(params: &'a TruckParams, road: &Road) -> Lookahead<'a> {
        let table = Box::leak(Box::new(PlanTable::of(params)));
        Lookahead::new(params, table, road, 0.0, 20.0, 150, SetSpeeds::default())
    }

    #[test]
    fn lookahead_cruise_holds_on_flat_and_brakes_on_steep_descent() {
        let params = presets::vecto40t();
        let v_cc = SetSpeeds::default().v_cc;
        let cruise = Policy::Cruise {
            v_ref: v_cc,
            until_m: f64::INFINITY,
        };
        let flat = RoadBuilder::new("flat", 10.0).flat(4000.0).build();
        let out = model(&params, &flat).run(v_cc, cruise);
        assert_eq!(out.brake_j, 0.0);
        assert!((out.min_v - v_cc).abs() < 1e-9 && (out.peak - v_cc).abs() < 1e-9);
        // 3 km at -4 %: the brakes must absorb roughly the potential energy minus the losses.
        let descent = RoadBuilder::new("d", 10.0).ramp(3000.0, -0.04).build();
        let out = model(&params, &descent).run(v_cc, cruise);
        let potential = params.k_g() * 0.04 * 3000.0;
        assert!(
            out.brake_j > 0.3 * potential && out.brake_j < potential,
            "{}",
            out.brake_j
        );
    }

    #[test]
    fn coasting_on_flat_road_never_rises() {
        let params = presets::thesis();
        let sp = SetSpeeds::default();
        let flat = RoadBuilder::new("flat", 10.0).flat(4000.0).build();
        let out = model(&params, &flat).run(
            sp.v_cc,
            Policy::Coast {
                after_m: 0.0,
                floor: sp.v_cc - 5.0,
            },
        );
        assert!(!out.rises_above_cc);
        assert!(
            (out.min_v - (sp.v_cc - 5.0)).abs() < 1e-9,
            "the engine holds the floor"
        );
    }
}
