//! Self-validation: the predictor scores its own earlier predictions against the speeds later
//! measured, next to constant speed, and is trusted only while it is not the worse of the two.
//! [`DuePoints`], the matching of predicted points to later observations, is shared with the
//! `auto` classifier's checks.

use std::collections::VecDeque;

use super::{push_capped, SwitchedGreybox};
use crate::predict::{Horizon, Observation, Trajectory};

/// An observation measures a predicted point when it is at most this far from the point's time
/// [s]: half the 1 s sample period the predictors run at, so each point meets one observation.
pub(crate) const MATCH_TOLERANCE_S: f64 = 0.5;

/// Predicted points `(time, payload)` waiting, in increasing time, for the observation that
/// measures them.
#[derive(Debug, Clone)]
pub(crate) struct DuePoints<P>(VecDeque<(f64, P)>);

impl<P> Default for DuePoints<P> {
    fn default() -> Self {
        DuePoints(VecDeque::new())
    }
}

impl<P> DuePoints<P> {
    /// Adds a point later than every one held.
    pub(crate) fn push(&mut self, t: f64, payload: P) {
        self.0.push_back((t, payload));
    }

    /// Drops every point due by the observation at `t_obs` and hands those it measures (within
    /// [`MATCH_TOLERANCE_S`]) to `score`; a point skipped by a gap in the observations is lost.
    pub(crate) fn mature(&mut self, t_obs: f64, mut score: impl FnMut(P)) {
        while self
            .0
            .front()
            .is_some_and(|&(t, _)| t <= t_obs + MATCH_TOLERANCE_S)
        {
            let (t, payload) = self.0.pop_front().expect("front exists");
            if (t - t_obs).abs() <= MATCH_TOLERANCE_S {
                score(payload);
            }
        }
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub(crate) fn clear(&mut self) {
        self.0.clear();
    }
}

/// One of the predictor's own predictions, scored against later measurements.
#[derive(Debug, Clone)]
struct Check {
    /// Speed at issue (what constant speed predicts) [m/s].
    v_const: f64,
    /// Predicted speeds at the scored horizon points.
    points: DuePoints<f64>,
}

/// Exponentially forgotten squared errors of the model and of constant speed on matured
/// checks, and their weight (the number of scored points, forgotten alike), and the verdict.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Validation {
    pub sse_model: f64,
    pub sse_constant: f64,
    pub weight: f64,
    last_t: f64,
    distrusted: bool,
}

impl Validation {
    /// Forgets the scores by `exp(-elapsed / VALIDATION_TAU_S)` up to `t`.
    pub(crate) fn forget_until(&mut self, t: f64) {
        if self.weight > 0.0 {
            let f = (-(t - self.last_t).max(0.0) / VALIDATION_TAU_S).exp();
            self.sse_model *= f;
            self.sse_constant *= f;
            self.weight *= f;
        }
        self.last_t = t;
        self.decide();
    }

    /// Scores one matured point: the model's and constant speed's errors against the measured
    /// speed (the radar noise adds the same variance to both).
    pub(crate) fn add(&mut self, model_error: f64, constant_error: f64) {
        self.sse_model += model_error * model_error;
        self.sse_constant += constant_error * constant_error;
        self.weight += 1.0;
        self.decide();
    }

    /// The verdict, with a hysteresis of [`VERDICT_HYSTERESIS`] around equal errors: a verdict
    /// that flips on every batch of matured points (they mature together every 10 s) switched
    /// the MPC between two predictions every 10 s, and it braked at each switch to the lower one
    /// (SUMO hilly20 seed 1, p2_1 at 350-420 s, 4-7 kN for 3 s of every 10).
    fn decide(&mut self) {
        let (m, c) = (self.sse_model, self.sse_constant);
        self.distrusted = if self.weight < VALIDATION_MIN_WEIGHT {
            false
        } else if self.distrusted {
            m > c * (1.0 - VERDICT_HYSTERESIS)
        } else {
            m > c * (1.0 + VERDICT_HYSTERESIS)
        };
    }

    /// Whether the model may be used: without enough evidence yes, else only while its errors
    /// are not larger than constant speed's (by the hysteresis).
    pub fn trusts_model(&self) -> bool {
        !self.distrusted
    }
}

/// Relative margin of the errors around equality by which a verdict must be beaten to flip.
const VERDICT_HYSTERESIS: f64 = 0.1;

/// Time between two self-validation predictions [s].
const CHECK_EVERY_S: f64 = 10.0;
/// Horizon points scored per check [s]: every 10 s up to the 150 s MPC horizon.
const CHECK_STEPS_S: [f64; 15] = [
    10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0,
];
/// Forgetting time constant of the validation errors [s]: long enough to span a few hills.
const VALIDATION_TAU_S: f64 = 300.0;
/// Scored points needed before the self-validation may distrust the model (with up to 15 checks
/// alive, one point each every 10 s: about 20 s of matured checks): without evidence the
/// structurally complete model is used.
const VALIDATION_MIN_WEIGHT: f64 = 30.0;

/// A predictor's self-check: its stored own predictions, their scores and the verdict (the grey
/// box's and the truck prior's).
#[derive(Debug, Clone)]
pub(crate) struct SelfCheck {
    checks: VecDeque<Check>,
    next_check_t: f64,
    validation: Validation,
}

impl Default for SelfCheck {
    fn default() -> Self {
        SelfCheck {
            checks: VecDeque::new(),
            next_check_t: f64::NEG_INFINITY,
            validation: Validation::default(),
        }
    }
}

impl SelfCheck {
    /// Length of the stored predictions [s]: the last scored point.
    pub(crate) const HORIZON_S: f64 = CHECK_STEPS_S[CHECK_STEPS_S.len() - 1];

    /// Scores the matured points of earlier self-predictions against the measured speed (the
    /// radar noise adds the same variance to both errors).
    pub(crate) fn score(&mut self, obs: &Observation) {
        let v = &mut self.validation;
        v.forget_until(obs.t);
        for c in self.checks.iter_mut() {
            c.points
                .mature(obs.t, |vp| v.add(vp - obs.v, c.v_const - obs.v));
        }
        self.checks.retain(|c| !c.points.is_empty());
    }

    /// Whether a new check is due at `t` (every [`CHECK_EVERY_S`]).
    pub(crate) fn due(&self, t: f64) -> bool {
        t >= self.next_check_t
    }

    /// Stores the model's prediction made at `t` (trusted or not; None: nothing this time) at the
    /// scored horizon points; the next check is due [`CHECK_EVERY_S`] later either way.
    pub(crate) fn store(&mut self, t: f64, prediction: Option<Trajectory>) {
        self.next_check_t = t + CHECK_EVERY_S;
        if let Some(p) = prediction {
            let mut points = DuePoints::default();
            for dt in CHECK_STEPS_S {
                points.push(p.t[0] + dt, p.speed_at(p.t[0] + dt));
            }
            // All checks whose points can still mature, plus slack.
            push_capped(
                &mut self.checks,
                Check {
                    v_const: p.v[0],
                    points,
                },
                CHECK_STEPS_S.len() + 2,
            );
        }
    }

    /// The self-validation scores (model vs constant speed on its own matured predictions).
    pub(crate) fn validation(&self) -> Validation {
        self.validation
    }
}

impl SwitchedGreybox {
    /// Every [`CHECK_EVERY_S`] stores the model's prediction (trusted or not).
    pub(super) fn issue_check(&mut self, obs: &Observation) {
        if self.self_check.due(obs.t) {
            let h = Horizon {
                length_s: SelfCheck::HORIZON_S,
                dt: 1.0,
            };
            let p = self.model_prediction(&h);
            self.self_check.store(obs.t, p);
        }
    }

    /// The self-validation scores (model vs constant speed on its own matured predictions).
    pub fn validation(&self) -> Validation {
        self.self_check.validation()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_flips_only_when_beaten_by_the_hysteresis() {
        let mut v = Validation::default();
        // Without evidence the model is trusted, whatever its errors.
        for _ in 0..(VALIDATION_MIN_WEIGHT as usize - 1) {
            v.add(2.0, 1.0);
        }
        assert!(v.trusts_model());
        // Equal errors from then on: the first verdict (distrust) holds though the model's
        // share of the error keeps shrinking, until it is beaten by the hysteresis.
        v.add(2.0, 1.0);
        assert!(!v.trusts_model());
        let mut flips_back_after = None;
        for k in 0..10_000 {
            v.add(1.0, 1.0);
            if v.trusts_model() {
                flips_back_after = Some(k);
                break;
            }
            let ratio = v.sse_model / v.sse_constant;
            assert!(
                ratio > 1.0 - VERDICT_HYSTERESIS,
                "distrusted at ratio {ratio}"
            );
        }
        assert!(
            flips_back_after.is_none(),
            "equal errors never beat the hysteresis"
        );
        // A model clearly better wins the trust back, and alternating errors around equality
        // do not flip it again.
        for _ in 0..5000 {
            v.add(0.5, 1.0);
        }
        assert!(v.trusts_model());
        for k in 0..2000 {
            let (m, c) = if k % 2 == 0 { (1.04, 1.0) } else { (1.0, 1.04) };
            v.add(m, c);
            assert!(v.trusts_model(), "flipped at {k}");
        }
    }

    #[test]
    fn due_points_are_scored_by_the_observation_at_their_time_and_lost_in_a_gap() {
        let mut d = DuePoints::default();
        for (t, p) in [(10.0, 'a'), (11.0, 'b'), (20.0, 'c'), (30.0, 'd')] {
            d.push(t, p);
        }
        let mut got = Vec::new();
        // Nothing is due before its time less the tolerance.
        d.mature(9.4, |p| got.push(p));
        assert!(got.is_empty());
        d.mature(10.3, |p| got.push(p));
        assert_eq!(got, ['a']);
        // An observation gap jumps over 11 s and 20 s: both are dropped unscored.
        d.mature(25.0, |p| got.push(p));
        assert_eq!(got, ['a']);
        d.mature(29.5, |p| got.push(p));
        assert_eq!(got, ['a', 'd']);
        assert!(d.is_empty());
    }

    #[test]
    fn validation_forgets_with_its_time_constant_and_distrusts_only_on_evidence() {
        let mut v = Validation {
            sse_model: 2.0 * VALIDATION_MIN_WEIGHT,
            sse_constant: VALIDATION_MIN_WEIGHT,
            weight: 2.0 * VALIDATION_MIN_WEIGHT,
            last_t: 0.0,
            distrusted: false,
        };
        // Worse than constant speed with enough evidence: not trusted (once decided).
        v.forget_until(0.0);
        assert!(!v.trusts_model());
        v.forget_until(VALIDATION_TAU_S * 2f64.ln());
        assert!((v.weight - VALIDATION_MIN_WEIGHT).abs() < 1e-9, "{v:?}");
        assert!((v.sse_model / v.sse_constant - 2.0).abs() < 1e-12);
        // Once the evidence has faded below the minimum weight the model is used again.
        v.forget_until(VALIDATION_TAU_S * 2f64.ln() + 1.0);
        assert!(v.trusts_model());
        // Time never runs backwards in the forgetting.
        let w = v.weight;
        v.forget_until(0.0);
        assert_eq!(v.weight, w);
    }
}
