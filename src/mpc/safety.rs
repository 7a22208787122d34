//! Safety outside the QP: why the emergency law drives ([`FallbackReason`]), the law itself,
//! the leader now and while the radar is blind, and the robust bound of the QP's minimum gap.

use serde::Serialize;

use crate::follow::safety::{blind_stop, required_decel};
use crate::follow::FollowerInput;
use crate::predict::Observation;
use crate::road::Road;
use crate::sysid::stats;
use crate::vehicle::{Command, Truck};

use super::plan::sample_trajectory;
use super::{MpcFollower, TIME_EPS_S};

/// The leader's acceleration is the slope of its radar speed over this last stretch [s].
const LEADER_ACCEL_WINDOW_S: f64 = 1.0;
/// Fewer radar samples than this in the window give no slope (half the window at 10 Hz).
const LEADER_ACCEL_MIN_SAMPLES: usize = 5;
/// Hard braking is seen sooner over the last 0.3 s (4 samples at 10 Hz, slope noise 0.56 m/s^2
/// at the radar's 0.125 m/s): a slope below [`HARD_BRAKING_MPS2`] there (5.4 sigma, about one
/// false alarm in 3e7 samples) is taken at once instead of the 1 s slope, which reaches it only
/// late in its window.
const HARD_BRAKING_WINDOW_S: f64 = 0.3;
const HARD_BRAKING_MIN_SAMPLES: usize = 4;
const HARD_BRAKING_MPS2: f64 = -3.0;
/// The QP assumes a braking leader brakes on to a stop only when its speed has also fallen at
/// [`LEADER_BRAKING_MPS2`] over this longer stretch [s] (slope noise about 0.05 m/s^2 at 10 Hz,
/// so -0.5 is 10 sigma), or when it brakes hard ([`HARD_BRAKING_MPS2`]). On the 1 s slope alone
/// (3.5 sigma) about one solve in 300 behind a leader slowing gently at 0.1-0.3 m/s^2 (an MPC
/// truck coasting into a climb) took it for a leader stopping within a minute, and the plan
/// braked at 6 m/s^2 for a second (SUMO hilly20, seed 1, last truck of the LACC platoon at 16.5
/// km: 25 -> 18 m/s with the gap at 63 m and the leader at 24 m/s).
const LEADER_BRAKING_CONFIRM_S: f64 = 2.0;
/// A leader decelerating harder than this [m/s^2] is braking and assumed to brake on to a stop:
/// 3.5 times the slope noise of [`MpcFollower::leader_accel`], and the threshold of
/// [`required_decel`].
pub(super) const LEADER_BRAKING_MPS2: f64 = -0.5;
/// The emergency law brakes 20 % harder than kinematics demand, for the leader's deceleration
/// estimate lagging its slope window.
const KINEMATIC_MARGIN: f64 = 1.2;
/// Cap on the kinematic deceleration [m/s^2]: [`required_decel`] is infinite at the floor, and
/// any value far above the brakes' reach commands full braking alike.
const KINEMATIC_CAP_MPS2: f64 = 1e3;
/// Catching up with a leader lost by range: a proportional speed loop to `v_max_mps` [1/s] and
/// its acceleration limit [m/s^2], gentle as a free-driving ACC.
const CATCH_UP_GAIN_PER_S: f64 = 0.3;
const CATCH_UP_MAX_ACCEL_MPS2: f64 = 0.5;

/// Why the safety law, not the QP plan, drives the truck.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackReason {
    /// The radar (or the propagated estimate while blind) reports a gap below the safe distance,
    /// or stopping behind the braking leader needs more than `emergency_trigger_decel_mps2`.
    GapBelowSafe,
    /// The last QP failed or was infeasible.
    QpFailed,
    /// No leader seen yet, or not for longer than the dropout hold.
    TargetLost,
    /// The predictor returned no trajectory.
    NoPrediction,
}

/// The leader when it was last seen.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sighting {
    pub(super) t: f64,
    pub(super) obs: Observation,
}

impl MpcFollower {
    /// Keeps the leader's radar speed at `t` for [`MpcFollower::leader_accel`] and
    /// [`MpcFollower::leader_braking`], dropping samples older than [`LEADER_BRAKING_CONFIRM_S`].
    pub(super) fn note_leader_speed(&mut self, t: f64, v: f64) {
        self.lead_history.push_back((t, v));
        while self
            .lead_history
            .front()
            .is_some_and(|&(tk, _)| tk < t - LEADER_BRAKING_CONFIRM_S - TIME_EPS_S)
        {
            self.lead_history.pop_front();
        }
    }

    /// The leader's radar speeds of the last `window_s` seconds.
    fn lead_window(&self, window_s: f64) -> impl Iterator<Item = (f64, f64)> + Clone + '_ {
        let t_last = self.lead_history.back().map_or(0.0, |x| x.0);
        self.lead_history
            .iter()
            .copied()
            .filter(move |&(t, _)| t >= t_last - window_s - TIME_EPS_S)
    }

    /// The leader's deceleration when the QP is to assume it brakes on to a stop (see
    /// [`LEADER_BRAKING_CONFIRM_S`]): [`MpcFollower::leader_accel`] when that is below
    /// [`LEADER_BRAKING_MPS2`] and either hard braking or confirmed by the longer slope.
    pub(super) fn leader_braking(&self) -> Option<f64> {
        let a = self.leader_accel();
        if a >= LEADER_BRAKING_MPS2 {
            return None;
        }
        if a < HARD_BRAKING_MPS2 {
            return Some(a);
        }
        let long = self.lead_window(LEADER_BRAKING_CONFIRM_S);
        (long.clone().count() >= LEADER_ACCEL_MIN_SAMPLES
            && stats::ls_slope(long).is_some_and(|slope| slope < LEADER_BRAKING_MPS2))
        .then_some(a)
    }

    /// Leader acceleration [m/s^2]: least-squares slope of its speed over the last second (the
    /// radar speed noise of 0.125 m/s gives a slope noise of about 0.14 m/s^2 at 10 Hz), or the
    /// slope over the last [`HARD_BRAKING_WINDOW_S`] when that shows hard braking; 0 with fewer
    /// than [`LEADER_ACCEL_MIN_SAMPLES`].
    pub(super) fn leader_accel(&self) -> f64 {
        let window = self.lead_window(LEADER_ACCEL_WINDOW_S);
        if window.clone().count() < LEADER_ACCEL_MIN_SAMPLES {
            return 0.0;
        }
        let long = stats::ls_slope(window).unwrap_or(0.0);
        let recent = self.lead_window(HARD_BRAKING_WINDOW_S);
        let short = (recent.clone().count() >= HARD_BRAKING_MIN_SAMPLES)
            .then(|| stats::ls_slope(recent))
            .flatten()
            .unwrap_or(0.0);
        if short < HARD_BRAKING_MPS2 {
            short.min(long)
        } else {
            long
        }
    }

    /// Why the safety law drives now (None: the plan drives), from the leader now (see
    /// [`MpcFollower::leader_now`]); the last QP's failure is added by the caller.
    pub(super) fn fallback_reason(
        &self,
        input: &FollowerInput,
        leader: Option<(f64, f64)>,
    ) -> Option<FallbackReason> {
        let c = &self.config;
        let safe = c.safe_gap_m();
        let gap_now = leader.map(|(rear, _)| rear - input.gps.position_m);
        let required = match leader {
            Some((rear, v_lead)) if input.radar.target_present => required_decel(
                rear - input.gps.position_m,
                c.emergency_floor_m,
                input.gps.speed_mps,
                v_lead,
                self.leader_accel(),
            ),
            _ => 0.0,
        };
        match gap_now {
            None => Some(FallbackReason::TargetLost),
            Some(g) if g < safe => Some(FallbackReason::GapBelowSafe),
            Some(_) if required > c.emergency_trigger_decel_mps2 => {
                Some(FallbackReason::GapBelowSafe)
            }
            Some(g) if self.in_emergency && g < safe + c.emergency_exit_margin_m => {
                Some(FallbackReason::GapBelowSafe)
            }
            Some(_) if self.no_prediction => Some(FallbackReason::NoPrediction),
            Some(_) => None,
        }
    }

    /// Leader (rear position, speed) now: measured, or propagated from the prediction while blind.
    pub(super) fn leader_now(&self, input: &FollowerInput) -> Option<(f64, f64)> {
        let own = input.gps.position_m;
        if input.radar.target_present && input.radar.gap_m.is_finite() {
            return Some((
                own + input.radar.gap_m,
                input.gps.speed_mps + input.radar.relative_speed_mps,
            ));
        }
        let seen = self.last_seen?;
        if input.t - seen.t > self.config.dropout_hold_s || self.prediction.is_empty() {
            return None;
        }
        let (s, v) = sample_trajectory(&self.prediction, input.t);
        let (ws, wv) = self.worst_case(&seen, input.t);
        // The emergency check while blind uses the worst case.
        Some((s.min(ws) - self.config.leader_length_m, v.min(wv)))
    }

    /// Leader front position and speed at `t` if it braked at the guarded deceleration since it
    /// was last seen, or harder if it was seen braking harder (a leader braking into a dropout
    /// does not ease off because the radar went blind).
    pub(super) fn worst_case(&self, seen: &Sighting, t: f64) -> (f64, f64) {
        let guard = self.config.leader_max_decel_mps2;
        if guard <= 0.0 {
            return (f64::INFINITY, f64::INFINITY);
        }
        let a = guard.max(-self.leader_accel());
        let dt = (t - seen.t).max(0.0);
        let v0 = seen.obs.v.max(0.0);
        let stop = v0 / a;
        let tt = dt.min(stop);
        (
            seen.obs.s + v0 * tt - 0.5 * a * tt * tt,
            (v0 - a * dt).max(0.0),
        )
    }

    /// Lowers the safety bound to a leader that, over the first `robust_horizon_s`, decelerates
    /// as a truck coasting in gear on the grade at its position (at least at
    /// `robust_min_decel_mps2`, never accelerating), then drives as predicted from where that
    /// left it. Between solves (1 s) the follower can brake far harder than a coasting truck
    /// slows, so guarding the first seconds is enough to keep the gap when the prediction errs.
    /// `start` is the leader's rear position and speed at the plan's start.
    pub(super) fn robust_bound(&self, start: (f64, f64), dt: f64, pred: &[f64], safe: &mut [f64]) {
        let c = &self.config;
        if c.robust_horizon_s <= 0.0 || pred.is_empty() {
            return;
        }
        let (mut s, mut v) = (start.0, start.1.max(0.0));
        let mut deficit = 0.0;
        for k in 0..safe.len() {
            let tk = k as f64 * dt;
            if tk <= c.robust_horizon_s + TIME_EPS_S {
                deficit = (pred[k] - s).max(deficit);
                (s, v) = self.robust_step(s, v, dt);
            }
            safe[k] = safe[k].min(pred[k] - deficit);
        }
    }

    /// One step of the robust leader: coasting in the gear a shift strategy picks, on the grade
    /// at its position, at least at `robust_min_decel_mps2` (Euler on speed, trapezoid on
    /// position).
    fn robust_step(&self, s: f64, v: f64, dt: f64) -> (f64, f64) {
        let p = &self.leader_model;
        let gear = p.shift.initial_gear(p, v);
        let drag = (-p.k_e(gear) * p.coast_torque(v, gear)).max(0.0);
        let slope = self.road.slope(s + self.config.leader_length_m);
        let a_coast = -(p.resistance_on(v, slope) + drag) / p.m_tot(gear);
        let a = a_coast.min(-self.config.robust_min_decel_mps2);
        let v_next = (v + a * dt).max(0.0);
        (s + 0.5 * (v + v_next) * dt, v_next)
    }

    /// Whether the leader was lost by range (the follower fell behind), not by a sensor fault:
    /// last seen farther than `lost_far_gap_m` with the gap opening. A leader lost while the
    /// gap was closing cannot have left the range.
    fn lost_by_range(&self) -> bool {
        self.last_gap_m > self.config.lost_far_gap_m && self.last_relative_mps >= 0.0
    }

    /// The emergency gap law: never accelerates, brakes at least as hard as needed to match the
    /// leader's speed before the gap shrinks to `emergency_floor_m`.
    ///
    /// Assumptions: the command acts one control step after the measurement (the reaction time,
    /// covered by `KINEMATIC_MARGIN` and the floor); a leader seen braking brakes on at its
    /// measured deceleration to a stop; a leader not seen brakes at the harder of
    /// `leader_max_decel_mps2` and its last measured deceleration from its last sighting to a
    /// stop, also after the dropout hold (unless lost by range): the follower stops behind that
    /// worst case rather than driving on blind.
    pub(super) fn safety_command(
        &self,
        input: &FollowerInput,
        truck: &Truck,
        road: &Road,
        leader: Option<(f64, f64)>,
    ) -> Command {
        let c = &self.config;
        let v = input.gps.speed_mps.max(0.0);
        let blind_worst = || {
            let seen = self.last_seen.filter(|_| !self.lost_by_range())?;
            let (s, v) = self.worst_case(&seen, input.t);
            s.is_finite().then_some((s - c.leader_length_m, v))
        };
        let leader = leader.or_else(blind_worst);
        let a_des = match leader {
            Some((rear, v_lead)) => {
                let gap = rear - input.gps.position_m;
                let rel = v_lead - v;
                // Towards the gap the QP keeps: with the braking gap on, a follower that only
                // holds the fixed safe gap after a cut-in hands the QP a gap it must brake hard
                // to restore, and one the leader's stop can close first (stress seed 10221).
                let target = c
                    .safe_gap_m()
                    .max(c.braking_gap_m(&truck.params, v, v_lead));
                let law = c.emergency_k_gap * (gap - target) + c.emergency_k_speed * rel;
                let a_lead = if input.radar.target_present {
                    self.leader_accel()
                } else {
                    -c.leader_max_decel_mps2.max(-self.leader_accel())
                };
                let kinematic = -KINEMATIC_MARGIN
                    * required_decel(gap, c.emergency_floor_m, v, v_lead, a_lead)
                        .min(KINEMATIC_CAP_MPS2);
                law.min(kinematic).min(0.0)
            }
            // Blind with nothing tracked: whatever is ahead is unknown, stop.
            None if input.radar.blind => return blind_stop(truck, road, c.blind_decel_mps2),
            // Lost by range: drive on like a free-driving ACC to catch up.
            None if self.lost_by_range() => (CATCH_UP_GAIN_PER_S * (c.v_max_mps - v))
                .clamp(-c.lost_target_decel_mps2, CATCH_UP_MAX_ACCEL_MPS2),
            // Nothing seen yet: no leader to slow down for (braking here stopped trucks on the
            // motorway), and none known to catch up with: hold the speed.
            None if self.last_gap_m.is_nan() => 0.0,
            None => -c.lost_target_decel_mps2,
        };
        let slope = road.slope(input.gps.position_m);
        let force = truck.params.m_tot(truck.gear) * a_des + truck.params.resistance_on(v, slope);
        truck.command_for_force(force)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    use super::*;
    use crate::mpc::MpcConfig;
    use crate::predict::ConstantSpeed;
    use crate::road::RoadBuilder;
    use crate::vehicle::presets;

    fn follower() -> MpcFollower {
        let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(1000.0).build());
        MpcFollower::new(
            MpcConfig::default(),
            Box::new(ConstantSpeed::new()),
            road,
            &presets::vecto40t(),
        )
    }

    /// Time [s] from the onset of braking at `decel` (at t = 10 s, radar speed noise of
    /// 0.125 m/s) until `leader_accel` reads below the emergency threshold's -3 m/s^2.
    fn detection_delay(decel: f64, seed: u64) -> f64 {
        let mut f = follower();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.125).unwrap();
        for k in 0..200 {
            let t = k as f64 * 0.1;
            let v = 20.0 - decel * (t - 10.0).max(0.0);
            f.note_leader_speed(t, v + noise.sample(&mut rng));
            if t > 10.0 && f.leader_accel() < HARD_BRAKING_MPS2 {
                return t - 10.0;
            }
        }
        f64::INFINITY
    }

    #[test]
    fn hard_braking_is_seen_within_the_reaction_time_the_gap_policy_assumes() {
        // The braking gap assumes brake_reaction_s = 0.4 s: detection plus one 0.1 s control
        // step. With the 1 s slope alone, a 6 m/s^2 stop reads -3 m/s^2 only half-way through
        // the window (0.5-0.6 s).
        let reaction = MpcConfig::default().brake_reaction_s;
        for seed in 0..20 {
            for decel in [5.0, 6.0, 8.0] {
                let d = detection_delay(decel, seed);
                assert!(
                    d <= reaction - 0.1 + 1e-9,
                    "{decel} m/s^2, seed {seed}: {d} s"
                );
            }
        }
    }

    #[test]
    fn radar_noise_alone_does_not_read_as_hard_braking() {
        // 5.4 sigma on the 0.3 s slope: no false alarm in 10^5 samples of a steady leader.
        let mut f = follower();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 0.125).unwrap();
        for k in 0..100_000 {
            f.note_leader_speed(k as f64 * 0.1, 20.0 + noise.sample(&mut rng));
            assert!(
                f.leader_accel() >= HARD_BRAKING_MPS2,
                "false alarm at sample {k}"
            );
        }
    }

    /// Control steps (of `n` at 10 Hz, radar speed noise 0.125 m/s) at which a leader slowing
    /// steadily at `decel` reads as braking on to a stop, on the 1 s slope alone and confirmed.
    fn braking_alarms(decel: f64, n: usize, seed: u64) -> (usize, usize) {
        let mut f = follower();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.125).unwrap();
        let (mut unconfirmed, mut confirmed) = (0, 0);
        for k in 0..n {
            let t = k as f64 * 0.1;
            f.note_leader_speed(t, 24.0 - decel * t + noise.sample(&mut rng));
            unconfirmed += usize::from(f.leader_accel() < LEADER_BRAKING_MPS2);
            confirmed += usize::from(f.leader_braking().is_some());
        }
        (unconfirmed, confirmed)
    }

    #[test]
    fn a_leader_slowing_gently_is_not_taken_for_one_braking_to_a_stop() {
        // At 0.2 m/s^2 (a truck coasting on the level) the 1 s slope (11 samples, noise
        // 0.12 m/s^2) is below -0.5 m/s^2 at 2.5 sigma, about 6 samples in 1000; the 2 s slope
        // (21 samples, 0.045 m/s^2) at 6.7 sigma: never in 6000 samples (about 1e-7).
        let (unconfirmed, confirmed) = braking_alarms(0.2, 6000, 3);
        assert!(unconfirmed > 10, "{unconfirmed} alarms on the 1 s slope");
        assert_eq!(confirmed, 0);
    }

    #[test]
    fn a_leader_braking_at_one_metre_per_second_squared_is_confirmed_within_two_seconds() {
        // Both slopes read -1 m/s^2 +- 0.14 once their windows hold only the braking: every
        // sample after the first 2 s, bar none in 200 (4 sigma on the 1 s slope).
        let mut f = follower();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.125).unwrap();
        for k in 0..200 {
            let t = k as f64 * 0.1;
            f.note_leader_speed(t, 24.0 - t + noise.sample(&mut rng));
            if t >= 2.0 {
                let a = f.leader_braking();
                assert!(a.is_some_and(|a| a < -0.5), "t {t}: {a:?}");
            }
        }
    }
}
