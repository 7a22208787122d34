//! Perfect information: the true future of the leader from the simulation. Only for the
//! closed-loop comparison (a log has no future to look into).

use std::sync::Arc;

use super::{interp, Horizon, Observation, Predictor, Trajectory};

/// The leader's true trajectory, sampled in time.
#[derive(Debug, Clone, Default)]
pub struct TrueTrajectory {
    pub t: Vec<f64>,
    pub s: Vec<f64>,
    pub v: Vec<f64>,
}

#[derive(Debug, Clone)]
pub struct PerfectInformation {
    truth: Arc<TrueTrajectory>,
    now: Option<f64>,
    /// How far ahead the truth is known [s]; beyond it the speed there is held.
    reach_s: f64,
}

impl PerfectInformation {
    pub fn new(truth: Arc<TrueTrajectory>) -> Self {
        PerfectInformation {
            truth,
            now: None,
            reach_s: f64::INFINITY,
        }
    }

    /// Perfect information only `reach_s` ahead: past it the leader holds the speed it has
    /// there (constant speed from the end of what is known).
    pub fn with_reach(mut self, reach_s: f64) -> Self {
        self.reach_s = reach_s.max(0.0);
        self
    }
}

impl Predictor for PerfectInformation {
    fn name(&self) -> &'static str {
        "perfect"
    }

    fn observe(&mut self, obs: &Observation) {
        self.now = Some(obs.t);
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some(t0) = self.now else {
            return Trajectory::default();
        };
        let tr = &self.truth;
        let n = horizon.points();
        let t: Vec<f64> = (0..n).map(|k| t0 + k as f64 * horizon.dt).collect();
        // Past the end of the recorded run the leader keeps its last speed (not a phantom stop).
        let (t_end, s_end, v_end) = match (tr.t.last(), tr.s.last(), tr.v.last()) {
            (Some(&a), Some(&b), Some(&c)) => (a, b, c),
            _ => return Trajectory::default(),
        };
        let true_s = |x: f64| {
            if x > t_end {
                s_end + v_end * (x - t_end)
            } else {
                interp(&tr.t, &tr.s, x)
            }
        };
        let known_until = t0 + self.reach_s;
        let v_known = interp(&tr.t, &tr.v, known_until.min(t_end));
        let s = t
            .iter()
            .map(|&x| {
                if x > known_until {
                    true_s(known_until) + v_known * (x - known_until)
                } else {
                    true_s(x)
                }
            })
            .collect();
        let v = t
            .iter()
            .map(|&x| {
                if x > known_until {
                    v_known
                } else {
                    interp(&tr.t, &tr.v, x)
                }
            })
            .collect();
        Trajectory { t, s, v, std: None }
    }

    fn is_trained(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        self.now = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A leader accelerating at 0.1 m/s^2 from 20 m/s for 200 s.
    fn ramp() -> Arc<TrueTrajectory> {
        let t: Vec<f64> = (0..=200).map(f64::from).collect();
        Arc::new(TrueTrajectory {
            s: t.iter().map(|&x| 20.0 * x + 0.05 * x * x).collect(),
            v: t.iter().map(|&x| 20.0 + 0.1 * x).collect(),
            t,
        })
    }

    #[test]
    fn a_limited_reach_knows_the_truth_that_far_and_holds_its_speed_after() {
        let mut p = PerfectInformation::new(ramp()).with_reach(30.0);
        p.observe(&Observation {
            t: 10.0,
            s: 205.0,
            v: 21.0,
        });
        let h = Horizon {
            length_s: 100.0,
            dt: 1.0,
        };
        let tr = p.predict(&h);
        // Within the reach: the truth (at t = 10 + 20 s).
        assert!((tr.v[20] - 23.0).abs() < 1e-9 && (tr.s[20] - 645.0).abs() < 1e-9);
        // Past it: the speed at 40 s (24 m/s) held, the position continued from 40 s.
        let s40 = 20.0 * 40.0 + 0.05 * 1600.0;
        assert!((tr.v[80] - 24.0).abs() < 1e-9, "{}", tr.v[80]);
        assert!(
            (tr.s[80] - (s40 + 24.0 * 50.0)).abs() < 1e-9,
            "{}",
            tr.s[80]
        );
        // Unlimited, the whole truth.
        let mut full = PerfectInformation::new(ramp());
        full.observe(&Observation {
            t: 10.0,
            s: 205.0,
            v: 21.0,
        });
        assert!((full.predict(&h).v[80] - 29.0).abs() < 1e-9);
    }
}
