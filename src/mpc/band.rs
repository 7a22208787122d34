//! Falling back smoothly towards constant speed where the prediction is unsure (thesis 7.1).
//!
//! A predictor that tracks its errors (the ensemble) gives each point of its trajectory a
//! standard deviation `std`. The MPC acts on the predicted change of the leader's speed from now,
//! `d = v_pred - v_now`; where that change is small against its uncertainty it is as likely noise
//! as a coming change, and a follower that acts on it pays fuel for nothing. So the change is
//! shrunk by its signal-to-noise weight `d^2 / (d^2 + k std^2)` (the minimum-mean-square weight
//! of a change of size `d` measured with error `std`): a change well above its band is kept, one
//! inside it fades towards the constant-speed prediction, and without a band (every predictor
//! but the ensemble) nothing changes.
//!
//! `k` depends on the sign of the change, because the two mistakes do not cost alike. After a
//! false speed-up the follower has pulled for speed it must brake away (or cut power early) when
//! the gap closes: the energy bought is lost. After a false slowdown it has coasted and pulls
//! the speed back: it loses only the engine's efficiency on what it coasted. And a true speed-up
//! followed late only opens the gap for a while, a true slowdown followed late is braked. So
//! `[mpc] band_shrink_rise` (default 3) fades predicted speed-ups and `band_shrink_fall`
//! (default 0) trusts predicted slowdowns as the ensemble gives them (its mix already drops a
//! candidate worse than constant speed). On the zoo's tune logs (`ZOO_SPLIT=tune
//! ZOO_ROADS='long_haul|hilly' scripts/zoo-compare.sh`, README) the mean saving against constant
//! speed went from 0.405 % (k = 1 both ways) to 0.505 %, with no log above constant + 0.1 %;
//! trusting both (k = 0) gave 0.411 % and one log 0.32 % above constant (a human leader's
//! speed-up predicted before a descent, pulled for and braked away).

use crate::predict::Trajectory;

/// How much of a predicted change is trusted against its band: `k` for slowdowns and for
/// speed-ups.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Shrink {
    pub fall: f64,
    pub rise: f64,
}

/// `traj` with its speed changes from `v_now` shrunk by their signal-to-noise weight, positions
/// integrated again from the first (trapezoid, as `Trajectory::from_speeds`). Unchanged when
/// both shrinks are 0 or the trajectory carries no band of its length (then returned as it came:
/// the MPC calls this every solve, for every predictor).
pub(super) fn shrink_towards_constant(traj: Trajectory, v_now: f64, shrink: Shrink) -> Trajectory {
    let Some(std) = traj.std.as_ref().filter(|s| s.len() == traj.len()) else {
        return traj;
    };
    if (shrink.fall <= 0.0 && shrink.rise <= 0.0) || traj.is_empty() {
        return traj;
    }
    let v: Vec<f64> = traj
        .v
        .iter()
        .zip(std)
        .map(|(&v, &sd)| {
            let d = v - v_now;
            let k = if d > 0.0 { shrink.rise } else { shrink.fall };
            let noise = k * sd * sd;
            let w = if noise > 0.0 {
                d * d / (d * d + noise)
            } else {
                1.0
            };
            v_now + w * d
        })
        .collect();
    let mut s = Vec::with_capacity(v.len());
    s.push(traj.s[0]);
    for k in 1..v.len() {
        let h = traj.t[k] - traj.t[k - 1];
        s.push(s[k - 1] + 0.5 * (v[k - 1] + v[k]) * h);
    }
    Trajectory { s, v, ..traj }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOTH: Shrink = Shrink {
        fall: 1.0,
        rise: 1.0,
    };
    const OFF: Shrink = Shrink {
        fall: 0.0,
        rise: 0.0,
    };

    fn slowdown(std: f64) -> Trajectory {
        // The leader predicted to slow from 22 to 18 m/s over 40 s, then to hold.
        let v: Vec<f64> = (0..=60)
            .map(|k| 22.0 - 0.1 * (k as f64).min(40.0))
            .collect();
        let mut t = Trajectory::from_speeds(0.0, 100.0, 1.0, v);
        t.std = Some(vec![std; t.len()]);
        t
    }

    #[test]
    fn a_change_inside_its_band_fades_towards_constant_speed_and_one_far_outside_is_kept() {
        // At 40 s the predicted change is -4 m/s. With a 4 m/s band the weight is 1/2; with a
        // 0.4 m/s band 100/101; positions follow the shrunk speeds.
        let unsure = shrink_towards_constant(slowdown(4.0), 22.0, BOTH);
        assert!((unsure.v[40] - 20.0).abs() < 1e-9, "{}", unsure.v[40]);
        let sure = shrink_towards_constant(slowdown(0.4), 22.0, BOTH);
        assert!((sure.v[40] - (22.0 - 4.0 * 100.0 / 101.0)).abs() < 1e-9);
        // Shrunk speeds lie between the prediction and constant speed, and the positions
        // integrate them: the unsure leader is farther ahead at the end.
        let raw = slowdown(4.0);
        for k in 0..raw.len() {
            assert!(unsure.v[k] <= 22.0 + 1e-12 && unsure.v[k] >= raw.v[k] - 1e-12);
        }
        let expected_end = raw.s[0]
            + (1..raw.len())
                .map(|k| 0.5 * (unsure.v[k - 1] + unsure.v[k]))
                .sum::<f64>();
        assert!((unsure.s[60] - expected_end).abs() < 1e-9);
        assert!(unsure.s[60] > raw.s[60] + 10.0);
    }

    #[test]
    fn without_a_band_or_with_shrink_off_the_prediction_is_unchanged() {
        let mut no_band = slowdown(4.0);
        no_band.std = None;
        assert_eq!(
            shrink_towards_constant(no_band.clone(), 22.0, BOTH),
            no_band
        );
        assert_eq!(
            shrink_towards_constant(slowdown(4.0), 22.0, OFF),
            slowdown(4.0)
        );
    }

    #[test]
    fn speed_ups_and_slowdowns_are_shrunk_by_their_own_k() {
        // The slowdown mirrored into a speed-up from 22 to 26 m/s: at 40 s, +4 m/s in a 4 m/s
        // band. Rises only: the slowdown kept whole, the speed-up scaled by 16 / (16 + 3 x 16).
        let rises = Shrink {
            fall: 0.0,
            rise: 3.0,
        };
        assert_eq!(
            shrink_towards_constant(slowdown(4.0), 22.0, rises).v,
            slowdown(4.0).v
        );
        let mut speedup = slowdown(4.0);
        speedup.v.iter_mut().for_each(|v| *v = 44.0 - *v);
        let shrunk = shrink_towards_constant(speedup, 22.0, rises);
        assert!(
            (shrunk.v[40] - (22.0 + 4.0 / 4.0)).abs() < 1e-9,
            "{}",
            shrunk.v[40]
        );
    }
}
