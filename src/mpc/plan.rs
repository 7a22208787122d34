//! The plan in absolute time, the forces held between solves, and solves whose plan starts
//! after a latency (pending solves).

use crate::follow::FollowerInput;
use crate::predict::Trajectory;

use super::qp::{QpInstance, QpPlan, QpResult};
use super::relinearise::solve_relinearised;
use super::{FallbackReason, MpcFollower, TIME_EPS_S};

/// The last plan in absolute time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Time of the solve [s].
    pub t0: f64,
    pub qp: QpPlan,
}

impl Plan {
    /// Planned speed at absolute time `t` [m/s] (the reference speed).
    pub fn speed_at(&self, t: f64) -> f64 {
        interp_clamped(&self.qp.tau, &self.qp.v, t - self.t0)
    }

    /// Planned gap at absolute time `t` [m].
    pub fn gap_at(&self, t: f64) -> f64 {
        interp_clamped(&self.qp.tau, &self.qp.gap, t - self.t0)
    }

    /// The planned forces of the interval holding absolute time `t` (the last past the end).
    pub(super) fn forces_at(&self, t: f64) -> Forces {
        let tau = &self.qp.tau;
        let n = self.qp.traction_n.len().min(self.qp.brake_n.len());
        let k = tau
            .partition_point(|&x| x <= t - self.t0 + TIME_EPS_S)
            .saturating_sub(1)
            .min(n.saturating_sub(1));
        Forces {
            traction: self.qp.traction_n.get(k).copied().unwrap_or(0.0),
            retarding: self.qp.brake_n.get(k).copied().unwrap_or(0.0),
        }
    }
}

/// Linear interpolation of `y(x)` at `at`, held at the ends (NaN for mismatched inputs).
pub(super) fn interp_clamped(x: &[f64], y: &[f64], at: f64) -> f64 {
    if x.is_empty() || x.len() != y.len() {
        return f64::NAN;
    }
    if at <= x[0] {
        return y[0];
    }
    let i = x.partition_point(|&q| q <= at);
    if i >= x.len() {
        return y[y.len() - 1];
    }
    let w = (at - x[i - 1]) / (x[i] - x[i - 1]);
    y[i - 1] + w * (y[i] - y[i - 1])
}

/// Position and speed of a trajectory at `t`, extrapolated at the end speed past its end.
pub(super) fn sample_trajectory(tr: &Trajectory, t: f64) -> (f64, f64) {
    let n = tr.len();
    if t <= tr.t[0] {
        return (tr.s[0] - tr.v[0] * (tr.t[0] - t), tr.v[0]);
    }
    if t >= tr.t[n - 1] {
        return (tr.s[n - 1] + tr.v[n - 1] * (t - tr.t[n - 1]), tr.v[n - 1]);
    }
    (tr.position_at(t), tr.speed_at(t))
}

/// The forces held between solves [N].
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Forces {
    pub(super) traction: f64,
    /// Engine drag first, then brakes.
    pub(super) retarding: f64,
}

/// A regular solve whose plan starts at `t0` (see `MpcConfig::solve_latency_s`).
pub(super) struct PendingSolve {
    pub(super) t0: f64,
    pub(super) inst: QpInstance,
    /// Filled by [`MpcFollower::solve_pending`].
    pub(super) result: Option<QpResult>,
}

impl MpcFollower {
    /// Runs the pending solve, if any and not run yet. Needs nothing but the follower itself,
    /// so followers can run it in parallel with each other and with the rest of a simulation;
    /// the next [`FollowerController::command`] adopts its plan when it is due.
    pub fn solve_pending(&mut self) {
        if let Some(p) = self.pending.as_mut().filter(|p| p.result.is_none()) {
            let (inst, res) = solve_relinearised(&mut self.qp, p.inst.clone(), &self.road);
            p.inst = inst;
            p.result = Some(res);
        }
    }

    /// Whether a pending solve waits for [`MpcFollower::solve_pending`].
    pub fn has_pending_solve(&self) -> bool {
        self.pending.as_ref().is_some_and(|p| p.result.is_none())
    }

    /// Plans built with a latency that the radar at their start contradicted (and that were
    /// solved again at once).
    pub fn stale_plans(&self) -> u32 {
        self.stale_plans
    }

    /// Whether the radar at a plan's start confirms what a pending plan was built for: the
    /// leader's speed and the gap close to the plan's. Both ways: a leader slower than predicted
    /// eats the gap, a faster one leaves the follower to catch up later at more cost. (Checking
    /// only the slower side, in the SUMO benchmark with seed 3: follower fuel +1.0 % over no
    /// latency instead of +0.7 %, 1.3x the time below the safe distance.)
    fn confirms(&self, inst: &QpInstance, input: &FollowerInput) -> bool {
        let radar = &input.radar;
        if !(radar.target_present
            && radar.gap_m.is_finite()
            && radar.relative_speed_mps.is_finite())
            || inst.leader_v.is_empty()
        {
            return true;
        }
        let v_lead = input.gps.speed_mps + radar.relative_speed_mps;
        let planned_gap = inst.leader_rear_s[0] - inst.s0;
        (v_lead - inst.leader_v[0]).abs() <= self.config.stale_plan_speed_mps
            && (radar.gap_m - planned_gap).abs() <= self.config.stale_plan_gap_m
    }

    /// Whether a regular solve due at `t` can be skipped (event-triggered re-planning, see
    /// `MpcConfig::replan_max_interval_s`): the plan is younger than the maximum interval and
    /// the radar and GPS are in its tube.
    pub(super) fn plan_holds(&self, input: &FollowerInput) -> bool {
        let max_age = self.config.replan_max_interval_s;
        let Some(plan) = self.plan.as_ref().filter(|_| max_age > 0.0) else {
            return false;
        };
        let t = input.t;
        // The plan after the skip must still be followed at the next regular solve.
        if t + self.config.solve_interval_s > plan.t0 + max_age + TIME_EPS_S {
            return false;
        }
        let radar = &input.radar;
        if !(radar.target_present
            && radar.gap_m.is_finite()
            && radar.relative_speed_mps.is_finite()
            && !self.prediction.is_empty())
        {
            return false;
        }
        let v_lead = input.gps.speed_mps + radar.relative_speed_mps;
        let (_, v_predicted) = sample_trajectory(&self.prediction, t);
        let tube_v = self.config.replan_speed_tube_mps;
        (v_lead - v_predicted).abs() <= tube_v
            && (input.gps.speed_mps - plan.speed_at(t)).abs() <= tube_v
            && (radar.gap_m - plan.gap_at(t)).abs() <= self.config.replan_gap_tube_m
    }

    /// Adopts the pending plan once it has started (solving it first if nobody did), unless the
    /// radar now contradicts it: then the QP is solved again at once.
    pub(super) fn adopt_pending(&mut self, input: &FollowerInput) {
        let t = input.t;
        if !self
            .pending
            .as_ref()
            .is_some_and(|p| t + TIME_EPS_S >= p.t0)
        {
            return;
        }
        self.solve_pending();
        let Some(PendingSolve {
            t0,
            inst,
            result: Some(res),
        }) = self.pending.take()
        else {
            return;
        };
        if !self.confirms(&inst, input) {
            self.stale_plans += 1;
            self.solve_at_once = true;
            self.next_solve_t = t;
            return;
        }
        if self.adopt(t0, inst, res).is_some() {
            // Solve again at once (the failure shows as the QP status meanwhile).
            self.next_solve_t = t;
        }
    }

    /// Takes a solver result as the plan starting at `t0`; returns the fallback reason on failure.
    pub(super) fn adopt(
        &mut self,
        t0: f64,
        inst: QpInstance,
        res: QpResult,
    ) -> Option<FallbackReason> {
        self.solve_times_ms.push(res.solve_ms);
        if let Some(r) = self.record.as_mut() {
            r.push(inst);
        }
        self.status.qp = Some(res.status);
        self.status.solve_ms = res.solve_ms;
        self.status.iterations = res.iterations;
        match res.plan {
            Some(qp) => {
                self.status.slack_m = qp.max_slack_m;
                self.forces = Forces {
                    traction: qp.traction_n[0],
                    retarding: qp.brake_n[0],
                };
                self.plan = Some(Plan { t0, qp });
                None
            }
            None => Some(FallbackReason::QpFailed),
        }
    }
}
