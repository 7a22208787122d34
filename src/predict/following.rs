//! A truck ahead that is itself following a vehicle (issue 12): its speed is then set by that
//! vehicle, not by its own cruise control, and a predictor that learned its free cruise would
//! promise speed-ups it cannot make. [`FollowingBound`] wraps any predictor and, while the
//! target is close behind its own leader ([`is_following`]), bounds the predicted positions by
//! that leader's, held at its measured speed: the target stays at least [`MIN_GAP_M`] behind
//! it. The bound only ever lowers the prediction, so it is never less safe than the inner one.
//!
//! What a real truck knows of the vehicle ahead of its target: a 77 GHz radar often sees the
//! vehicle in front of a car (under and beside it) at short range, rarely through a truck;
//! V2V (a platoon's CACC) gives it exactly. The signal ([`AheadOfTarget`]) is whatever the
//! host measures; the SUMO plugin takes SUMO's leader of the target within 100 m.

use std::sync::{Arc, Mutex};

use super::{Estimates, Horizon, Observation, Predictor, Trajectory};

/// Time gap below which the target is taken to follow its own leader [s]: a truck's ACC holds
/// 1.5-3 s; above 3 s a vehicle ahead no longer sets its speed.
pub const FOLLOWING_TIME_GAP_S: f64 = 3.0;

/// Closest the target is assumed to get to its own leader [m] (a standstill gap).
pub const MIN_GAP_M: f64 = 2.0;

/// A measurement more than this older than the last observation is no longer used [s].
const STALE_S: f64 = 1.0;

/// The vehicle ahead of the target as measured at `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AheadOfTarget {
    pub t: f64,
    /// Bumper-to-bumper gap from the target to its leader [m].
    pub gap_m: f64,
    pub speed_mps: f64,
}

/// Whether a target at `target_speed_mps` with its own leader `gap_m` ahead follows it.
pub fn is_following(gap_m: f64, target_speed_mps: f64) -> bool {
    gap_m.is_finite() && gap_m < FOLLOWING_TIME_GAP_S * target_speed_mps.max(1.0)
}

/// Shared between the host that measures (it sets the vehicle ahead of the target, or None)
/// and the predictor that reads it.
#[derive(Debug, Clone, Default)]
pub struct FollowingSignal(Arc<Mutex<Option<AheadOfTarget>>>);

impl FollowingSignal {
    pub fn set(&self, ahead: Option<AheadOfTarget>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = ahead;
    }

    pub fn get(&self) -> Option<AheadOfTarget> {
        *self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

pub struct FollowingBound {
    inner: Box<dyn Predictor>,
    signal: FollowingSignal,
    last: Option<Observation>,
}

impl FollowingBound {
    pub fn new(inner: Box<dyn Predictor>, signal: FollowingSignal) -> FollowingBound {
        FollowingBound {
            inner,
            signal,
            last: None,
        }
    }

    /// Whether the bound applies now (the target follows a vehicle measured recently).
    pub fn bounding(&self) -> Option<AheadOfTarget> {
        let last = self.last?;
        self.signal
            .get()
            .filter(|a| (last.t - a.t).abs() <= STALE_S && is_following(a.gap_m, last.v))
    }
}

/// `traj` bounded by a vehicle `ahead` of its start position at constant speed.
pub fn bound(mut traj: Trajectory, ahead: &AheadOfTarget) -> Trajectory {
    let (Some(&t0), Some(&s0)) = (traj.t.first(), traj.s.first()) else {
        return traj;
    };
    let room = (ahead.gap_m - MIN_GAP_M).max(0.0);
    let v_ahead = ahead.speed_mps.max(0.0);
    for k in 0..traj.len() {
        let s_max = s0 + room + v_ahead * (traj.t[k] - t0);
        if traj.s[k] > s_max {
            traj.s[k] = s_max;
            traj.v[k] = traj.v[k].min(v_ahead);
        }
    }
    traj
}

impl Predictor for FollowingBound {
    pass_through_to_inner!();

    fn observe(&mut self, obs: &Observation) {
        if obs.is_finite() {
            self.last = Some(*obs);
        }
        self.inner.observe(obs);
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let traj = self.inner.predict(horizon);
        match self.bounding() {
            Some(ahead) => bound(traj, &ahead),
            None => traj,
        }
    }

    fn is_trained(&self) -> bool {
        self.inner.is_trained()
    }

    fn reset(&mut self) {
        self.last = None;
        self.inner.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::ConstantSpeed;

    fn constant_at(v: f64, signal: &FollowingSignal) -> FollowingBound {
        let mut p = FollowingBound::new(Box::new(ConstantSpeed::new()), signal.clone());
        p.observe(&Observation {
            t: 10.0,
            s: 1000.0,
            v,
        });
        p
    }

    #[test]
    fn detects_a_target_close_behind_its_leader() {
        // 22 m/s: 40 m is 1.8 s (an ACC's gap), 100 m is 4.5 s (free).
        assert!(is_following(40.0, 22.0));
        assert!(!is_following(100.0, 22.0));
        assert!(!is_following(f64::NAN, 22.0));
    }

    #[test]
    fn a_following_target_is_held_behind_its_slower_leader() {
        let signal = FollowingSignal::default();
        let p = constant_at(22.0, &signal);
        let free = p.predict(&Horizon::default());
        // A car 30 m ahead of the target at 15 m/s.
        signal.set(Some(AheadOfTarget {
            t: 10.0,
            gap_m: 30.0,
            speed_mps: 15.0,
        }));
        let held = p.predict(&Horizon::default());
        assert_eq!(held.s[0], free.s[0]);
        for k in 0..held.len() {
            let dt = held.t[k] - held.t[0];
            // Never closer to the car than the standstill gap, never above the inner prediction.
            assert!(held.s[k] <= 1000.0 + 30.0 - MIN_GAP_M + 15.0 * dt + 1e-9);
            assert!(held.s[k] <= free.s[k] && held.v[k] <= free.v[k]);
        }
        // Closing at 7 m/s on 28 m of room, it is at the car's speed after 4 s.
        assert!((held.speed_at(20.0) - 15.0).abs() < 1e-9);
        assert!((held.position_at(160.0) - (1028.0 + 15.0 * 150.0)).abs() < 1e-6);
    }

    #[test]
    fn free_stale_or_absent_leaders_leave_the_prediction_alone() {
        let signal = FollowingSignal::default();
        let p = constant_at(22.0, &signal);
        let free = p.predict(&Horizon::default());
        // 4.5 s ahead: not following.
        signal.set(Some(AheadOfTarget {
            t: 10.0,
            gap_m: 100.0,
            speed_mps: 15.0,
        }));
        assert_eq!(p.predict(&Horizon::default()), free);
        // Measured 5 s before the last observation: stale.
        signal.set(Some(AheadOfTarget {
            t: 5.0,
            gap_m: 30.0,
            speed_mps: 15.0,
        }));
        assert_eq!(p.predict(&Horizon::default()), free);
        signal.set(None);
        assert_eq!(p.predict(&Horizon::default()), free);
    }
}
