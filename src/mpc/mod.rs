//! The fuel-saving follower: a QP model predictive controller (section 5.3.9 of the thesis, after
//! its reference [9]) fed with the leader's predicted trajectory from any [`Predictor`].
//!
//! Every control step the follower turns radar and GPS into an [`Observation`] of the leader
//! (`s_leader = own position + radar gap + leader_length_m`, `v_leader = own speed + relative
//! speed`; positions are front bumpers, so `gap = s_leader - s_follower - leader_length_m`; with
//! the default length 0 the position difference is the gap) and feeds its predictor. Every
//! `solve_interval_s` it solves the QP of [`qp`] over the horizon and holds the plan's first
//! forces until the next solve.
//!
//! With `solve_latency_s > 0` a regular solve does not have to finish within the control step:
//! the QP is built from the measurements at `t` for a plan that starts at `t + solve_latency_s`
//! (own speed and position predicted over the latency with the forces applied meanwhile, the
//! leader profiles sampled from then on), and [`MpcFollower::solve_pending`] may run it at any
//! time before that, e.g. while a traffic simulator advances. The instance is fixed when it is
//! built, so the result does not depend on when it runs; a pending solve that nobody ran is run
//! by the [`FollowerController::command`] that adopts its plan. The first solve, the one after an
//! emergency and one replacing a plan the radar contradicts at its start (see
//! `stale_plan_speed_mps`) are solved at once.
//!
//! Safety outside the QP ([`FallbackReason`]): a gap law that never accelerates and brakes at
//! least as hard as kinematics demand takes over when the radar gap is below the safe distance,
//! when the QP fails or is infeasible, or when the leader has been out of sight longer than
//! `dropout_hold_s`. During a shorter dropout the last prediction is propagated in time, and the
//! QP's minimum-gap constraint guards against the leader braking at `leader_max_decel_mps2`
//! since it was last seen. With the radar on, that constraint holds over the first
//! `robust_horizon_s` against a leader slowing as a coasting truck on the grade ahead, harder
//! than any prediction (see `robust_bound`), so prediction errors do not eat the safe distance.
//! Nothing here panics; every failure is a readable [`MpcStatus`].

mod band;
mod config;
mod drivable;
mod instance;
mod plan;
pub mod qp;
mod relinearise;
mod safety;

use std::collections::VecDeque;
use std::sync::Arc;

use serde::Serialize;

use crate::follow::{FollowerController, FollowerInput};
use crate::predict::{Horizon, Observation, Predictor, Trajectory};
use crate::road::Road;
use crate::vehicle::{Command, Truck, TruckParams};

pub use config::MpcConfig;
pub use plan::Plan;
use plan::{sample_trajectory, Forces, PendingSolve};
pub use qp::{
    CrossCheck, FuelPrice, Grid, MpcQp, MpcWeights, QpInstance, QpPlan, QpResult, QpSettings,
    QpStatus,
};
pub use safety::FallbackReason;
use safety::Sighting;

/// Slack on comparisons of simulated times [s], which are sums of control steps (0.1 s is not
/// exact in binary).
const TIME_EPS_S: f64 = 1e-9;
/// Step of the leader prediction asked from the predictor and of the QP instance's profiles [s]:
/// the thesis' MPC step; the QP interpolates the profiles onto its own grid.
const PROFILE_DT_S: f64 = 1.0;

/// What the MPC did at the last control step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MpcStatus {
    pub t: f64,
    /// Status of the most recent QP solve (None before the first).
    pub qp: Option<QpStatus>,
    /// Wall time of the most recent solve [ms] and its interior-point iterations.
    pub solve_ms: f64,
    pub iterations: u32,
    /// Largest minimum-gap slack in the most recent plan [m].
    pub slack_m: f64,
    /// Set when the safety law drives the truck.
    pub fallback: Option<FallbackReason>,
    /// Whether the radar saw the leader at this step.
    pub target_present: bool,
    /// Seconds since the leader was last seen (0 when seen now).
    pub dropout_s: f64,
}

/// The MPC follower behind [`FollowerController`].
pub struct MpcFollower {
    config: MpcConfig,
    predictor: Box<dyn Predictor>,
    road: Arc<Road>,
    /// The leader is assumed to be a truck like the follower (for the robust safety bound).
    leader_model: TruckParams,
    qp: MpcQp,
    horizon: Horizon,
    last_seen: Option<Sighting>,
    /// Radar gap and relative speed when the leader was last seen [m, m/s].
    last_gap_m: f64,
    last_relative_mps: f64,
    /// Leader speed samples of the last second (time, speed) for its acceleration.
    lead_history: VecDeque<(f64, f64)>,
    next_solve_t: f64,
    forces: Forces,
    u_prev_n: f64,
    plan: Option<Plan>,
    prediction: Trajectory,
    status: MpcStatus,
    in_emergency: bool,
    /// A regular solve built at an earlier step, its plan not started yet.
    pending: Option<PendingSolve>,
    /// The last deferred solve found no usable prediction.
    no_prediction: bool,
    /// Regular solves at `phase + k * solve_interval_s` (see [`MpcFollower::set_solve_phase`]).
    solve_phase_s: Option<f64>,
    /// The next solve is at once, not deferred: the last pending plan was stale.
    solve_at_once: bool,
    stale_plans: u32,
    solve_times_ms: Vec<f64>,
    record: Option<Vec<QpInstance>>,
}

impl MpcFollower {
    /// A follower for a truck with `params`. An invalid config is replaced field-wise by nothing:
    /// call [`MpcConfig::validate`] first to report errors; here out-of-range values are clamped
    /// by the QP (it never panics).
    pub fn new(
        config: MpcConfig,
        predictor: Box<dyn Predictor>,
        road: Arc<Road>,
        params: &TruckParams,
    ) -> MpcFollower {
        let grid = config.grid();
        let settings = config.qp_settings();
        let horizon = Horizon {
            length_s: (config.horizon_s
                + config.dropout_hold_s
                + config.solve_interval_s
                + config.solve_latency_s)
                .ceil(),
            dt: PROFILE_DT_S,
        };
        MpcFollower {
            qp: MpcQp::new(grid, settings, params.clone()),
            leader_model: params.clone(),
            config,
            predictor,
            road,
            horizon,
            last_seen: None,
            last_gap_m: f64::NAN,
            last_relative_mps: f64::NAN,
            lead_history: VecDeque::new(),
            next_solve_t: f64::NEG_INFINITY,
            forces: Forces::default(),
            u_prev_n: 0.0,
            plan: None,
            prediction: Trajectory::default(),
            status: MpcStatus {
                t: 0.0,
                qp: None,
                solve_ms: 0.0,
                iterations: 0,
                slack_m: 0.0,
                fallback: Some(FallbackReason::TargetLost),
                target_present: false,
                dropout_s: 0.0,
            },
            in_emergency: false,
            pending: None,
            no_prediction: false,
            solve_phase_s: None,
            solve_at_once: false,
            stale_plans: 0,
            solve_times_ms: Vec::new(),
            record: None,
        }
    }

    /// The QP, to switch its solvers for measurements.
    pub fn qp_mut(&mut self) -> &mut MpcQp {
        &mut self.qp
    }

    pub fn config(&self) -> &MpcConfig {
        &self.config
    }

    pub fn predictor(&self) -> &dyn Predictor {
        self.predictor.as_ref()
    }

    /// The last successful plan (reference speed, planned gap, forces).
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// The reference speed now (planned speed at `t`), if there is a plan.
    pub fn reference_speed(&self, t: f64) -> Option<f64> {
        self.plan.as_ref().map(|p| p.speed_at(t))
    }

    /// The leader prediction used at the last solve, in absolute time (1 s samples).
    pub fn leader_prediction(&self) -> &Trajectory {
        &self.prediction
    }

    /// Predicted leader speed `ahead_s` seconds after the last solve (NaN without a prediction).
    pub fn predicted_leader_speed(&self, ahead_s: f64) -> f64 {
        match self.prediction.t.first() {
            Some(&t0) => sample_trajectory(&self.prediction, t0 + ahead_s).1,
            None => f64::NAN,
        }
    }

    pub fn status(&self) -> &MpcStatus {
        &self.status
    }

    /// Wall time of every QP solve so far [ms].
    pub fn solve_times_ms(&self) -> &[f64] {
        &self.solve_times_ms
    }

    /// Puts the regular solves on the times `phase_s + k * solve_interval_s`, from the second
    /// solve on (the first is at the first command that sees a leader; a plan is then held
    /// between half and one and a half solve intervals once). A simulation of many followers
    /// spreads their solves evenly over its control steps this way.
    pub fn set_solve_phase(&mut self, phase_s: f64) {
        self.solve_phase_s = phase_s.is_finite().then_some(phase_s);
    }

    /// When the solve after one at `t` is due.
    fn next_regular_solve(&self, t: f64) -> f64 {
        let interval = self.config.solve_interval_s;
        match self.solve_phase_s {
            None => t + interval,
            Some(phase) => {
                // The first grid time at least half an interval after `t`; the 1e-6 keeps a
                // time exactly half an interval away on the earlier side of the rounding.
                let k = ((t + 0.5 * interval - phase) / interval - 1e-6).ceil();
                phase + k * interval
            }
        }
    }

    /// Start or stop keeping every QP instance (for benchmarks).
    pub fn record_instances(&mut self, on: bool) {
        self.record = on.then(Vec::new);
    }

    /// The recorded QP instances.
    pub fn take_instances(&mut self) -> Vec<QpInstance> {
        self.record.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Takes the radar's leader; `feed` says whether the predictor sees it too.
    fn observe(&mut self, input: &FollowerInput, feed: bool) {
        let Some(obs) = Observation::from_radar(
            input.t,
            &input.gps,
            &input.radar,
            self.config.leader_length_m,
        ) else {
            return;
        };
        if feed {
            self.predictor.observe(&obs);
        }
        self.last_seen = Some(Sighting { t: input.t, obs });
        self.last_gap_m = input.radar.gap_m;
        self.last_relative_mps = input.radar.relative_speed_mps;
        self.note_leader_speed(input.t, obs.v);
    }

    fn plan_command(&self, truck: &Truck) -> Command {
        let f = self.forces;
        truck.command_for_force(f.traction - f.retarding)
    }
}

impl FollowerController for MpcFollower {
    fn name(&self) -> &'static str {
        "mpc"
    }

    fn command(&mut self, input: &FollowerInput, truck: &Truck, road: &Road, _dt: f64) -> Command {
        let t = input.t;
        self.adopt_pending(input);
        // A predictor thinned to its sample period (1 s) takes its samples at the regular solves,
        // so every solve predicts from the leader as it is now. Fed at every control step, its
        // samples fell where the first sighting put them and a solve phase up to 0.9 s after
        // (SUMO hilly20 at 0.1 s steps, seeds 1-3: saving 1.38 % with solves in step, off,
        // 0.42 % with the phases of the round robin, 1.00 % with random ones).
        let feed =
            self.predictor.sample_period_s().is_none() || t + TIME_EPS_S >= self.next_solve_t;
        self.observe(input, feed);
        let present = input.radar.target_present;
        self.status.t = t;
        self.status.target_present = present;
        self.status.dropout_s = match self.last_seen {
            Some(s) if !present => t - s.t,
            _ => 0.0,
        };
        let leader = self.leader_now(input);
        let mut fallback = self.fallback_reason(input, leader);
        let had_emergency = self.in_emergency;
        self.in_emergency = fallback == Some(FallbackReason::GapBelowSafe);
        // Solve on the solve grid, and at once when the emergency law hands back. Regular
        // solves with a latency are only built here and solved later.
        let handback = had_emergency && !self.in_emergency;
        let due = leader.is_some() && (t + TIME_EPS_S >= self.next_solve_t || handback);
        // Event-triggered re-planning: a regular solve whose plan still holds is skipped and
        // the plan shifted (its forces for now applied).
        let shift = due
            && fallback.is_none()
            && !handback
            && !self.solve_at_once
            && self.pending.is_none()
            && self.plan_holds(input);
        if shift {
            self.next_solve_t = self.next_regular_solve(t);
            if let Some(plan) = &self.plan {
                self.forces = plan.forces_at(t);
            }
        }
        let due = due && !shift;
        let deferred = due
            && self.config.solve_latency_s > 0.0
            && self.plan.is_some()
            && !handback
            && !self.solve_at_once;
        if due {
            self.next_solve_t = self.next_regular_solve(t);
        }
        if due && !deferred {
            self.pending = None;
            self.no_prediction = false;
            self.solve_at_once = false;
            if let Some(reason) = self.solve(input, truck) {
                fallback = fallback.or(Some(reason));
                // Try again at the next control step.
                self.next_solve_t = t;
            }
        } else if self.status.qp.is_some_and(|s| !s.usable()) {
            fallback = fallback.or(Some(FallbackReason::QpFailed));
        }
        self.status.fallback = fallback;
        let cmd = match fallback {
            None => self.plan_command(truck),
            Some(_) => self.safety_command(input, truck, road, leader),
        };
        self.u_prev_n = match fallback {
            None => self.forces.traction - self.forces.retarding,
            // The force the safety command really applies (brakes capped at what they give).
            Some(_) => truck.net_force(&cmd),
        };
        if deferred {
            let latency = self.config.solve_latency_s;
            match self.build_instance(input, truck, latency, self.u_prev_n) {
                Some(inst) => {
                    self.no_prediction = false;
                    self.pending = Some(PendingSolve {
                        t0: t + latency,
                        inst,
                        result: None,
                    });
                }
                None => {
                    self.no_prediction = true;
                    self.next_solve_t = t;
                }
            }
        }
        cmd
    }
}
