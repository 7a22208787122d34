//! The QP instance of one solve, built from the measurements, the leader prediction and the
//! safety bounds.

use crate::follow::FollowerInput;
use crate::predict::Trajectory;
use crate::vehicle::Truck;

use super::band::{shrink_towards_constant, Shrink};
use super::drivable::cap_to_truck_reach;
use super::plan::sample_trajectory;
use super::qp::QpInstance;
use super::relinearise::solve_relinearised;
use super::{FallbackReason, MpcFollower, PROFILE_DT_S};

impl MpcFollower {
    /// The QP for a plan that starts `latency_s` after the measurements in `input`; `u_now_n` is
    /// the net force applied until then [N] (used only with a latency).
    pub(super) fn build_instance(
        &mut self,
        input: &FollowerInput,
        truck: &Truck,
        latency_s: f64,
        u_now_n: f64,
    ) -> Option<QpInstance> {
        let traj = self.predictor.predict(&self.horizon);
        if traj.is_empty()
            || traj.t.len() != traj.s.len()
            || traj.t.len() != traj.v.len()
            || !traj.s.iter().chain(&traj.v).all(|x| x.is_finite())
        {
            return None;
        }
        let seen = self.last_seen?;
        // Where the prediction is unsure its speed changes fade towards constant speed.
        let shrink = Shrink {
            fall: self.config.band_shrink_fall,
            rise: self.config.band_shrink_rise,
        };
        let traj = shrink_towards_constant(traj, seen.obs.v.max(0.0), shrink);
        // No faster than a truck like this one can drive (a promise of a leader running away
        // up a climb buys a run-up: module `drivable`).
        let traj = cap_to_truck_reach(traj, &self.leader_model, &self.road);
        let present = input.radar.target_present;
        let len = self.config.leader_length_m;
        let t = input.t;
        let t_plan = t + latency_s;
        // Profiles on a 1 s grid over the horizon; the QP interpolates them onto its own grid.
        let sample_dt = PROFILE_DT_S;
        let points = (self.config.horizon_s / sample_dt).ceil() as usize + 1;
        let tau: Vec<f64> = (0..points).map(|k| k as f64 * sample_dt).collect();
        let mut leader_rear_s = Vec::with_capacity(points);
        let mut leader_v = Vec::with_capacity(points);
        let mut leader_safe_s = Vec::with_capacity(points);
        // Anchor the prediction on the measured position now (the predictor may lag a sample).
        let (s_now, _) = sample_trajectory(&traj, t);
        let offset = if present {
            input.gps.position_m + input.radar.gap_m + len - s_now
        } else {
            0.0
        };
        // A leader measured braking is assumed to keep braking for the safety constraint.
        let braking_at = self.leader_braking().filter(|_| present);
        let braking = braking_at.is_some();
        let a_lead = braking_at.unwrap_or(0.0);
        let v_lead_now = seen.obs.v.max(0.0);
        let rear_now = input.gps.position_m + input.radar.gap_m;
        for &tk in &tau {
            let (s, v) = sample_trajectory(&traj, t_plan + tk);
            let rear = s + offset - len;
            leader_rear_s.push(rear);
            leader_v.push(v.max(0.0));
            let safe = if !present {
                rear.min(self.worst_case(&seen, t_plan + tk).0 - len)
            } else if braking {
                let stop = v_lead_now / -a_lead;
                let tt = (latency_s + tk).min(stop);
                rear.min(rear_now + v_lead_now * tt + 0.5 * a_lead * tt * tt)
            } else {
                rear
            };
            leader_safe_s.push(safe);
        }
        if present && !braking {
            // With a latency the guard starts where the prediction has the leader at the plan's
            // start: over the latency the truck still drives the previous plan, guarded from
            // its own start, and the emergency law checks every step. (Guarding from the
            // measurement instead cost 0.3 % fuel at 0.5 s latency: tests/mpc.rs.)
            let start = if latency_s > 0.0 {
                (leader_rear_s[0], leader_v[0])
            } else {
                (rear_now, v_lead_now)
            };
            self.robust_bound(start, sample_dt, &leader_rear_s, &mut leader_safe_s);
        }
        // A heavy or brake-faded follower keeps the gap from which it stops behind the leader's
        // hardest stop (at the follower's planned speed), where that exceeds the safe gap.
        let nominal_v = self.nominal_speeds(&tau, t_plan, input.gps.speed_mps.max(0.0));
        let safe_gap = self.config.safe_gap_m();
        for ((bound, &vf), &vl) in leader_safe_s.iter_mut().zip(&nominal_v).zip(&leader_v) {
            *bound -= (self.config.braking_gap_m(&truck.params, vf, vl) - safe_gap).max(0.0);
        }
        self.prediction = Trajectory {
            t: tau.iter().map(|x| t_plan + x).collect(),
            s: leader_rear_s.iter().map(|x| x + len).collect(),
            v: leader_v.clone(),
            std: None,
        };
        let gear = truck.gear.min(truck.params.n_gears().saturating_sub(1));
        let (mut v0, mut s0) = (input.gps.speed_mps.max(0.0), input.gps.position_m);
        let mut u_prev_n = self.u_prev_n;
        if latency_s > 0.0 {
            // Own truck over the latency under the force applied meanwhile (Euler on speed,
            // trapezoid on position, as the QP's own dynamics).
            let p = &truck.params;
            let a = (u_now_n - p.resistance_on(v0, self.road.slope(s0))) / p.m_tot(gear);
            let v1 = (v0 + a * latency_s).max(0.0);
            s0 += 0.5 * (v0 + v1) * latency_s;
            v0 = v1;
            u_prev_n = u_now_n;
        }
        let mut nominal_v = nominal_v;
        nominal_v[0] = v0;
        Some(QpInstance {
            v0,
            s0,
            gear,
            u_prev_n,
            sample_dt_s: sample_dt,
            leader_rear_s,
            leader_v,
            leader_safe_s,
            nominal_v,
        })
    }

    /// The last plan's speeds at `t_plan + tau` (the QP's linearisation point), or `v_now`
    /// throughout without a plan.
    fn nominal_speeds(&self, tau: &[f64], t_plan: f64, v_now: f64) -> Vec<f64> {
        match &self.plan {
            Some(p) => tau.iter().map(|&tk| p.speed_at(t_plan + tk)).collect(),
            None => vec![v_now; tau.len()],
        }
    }

    /// Solves the QP now; returns the fallback reason on failure.
    pub(super) fn solve(&mut self, input: &FollowerInput, truck: &Truck) -> Option<FallbackReason> {
        let Some(inst) = self.build_instance(input, truck, 0.0, 0.0) else {
            return Some(FallbackReason::NoPrediction);
        };
        let (inst, res) = solve_relinearised(&mut self.qp, inst, &self.road);
        self.adopt(input.t, inst, res)
    }
}
