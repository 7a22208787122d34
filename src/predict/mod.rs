//! Predictors of the truck ahead, one file each, behind the [`Predictor`] trait.
//!
//! A predictor is fed one [`Observation`] per sample (time, estimated leader position along the
//! road, measured leader speed) and returns, at any time, a predicted leader [`Trajectory`] over a
//! horizon, obtained by integrating its own predicted speed along the road map. Until it is trained
//! enough to be trusted it falls back to constant speed.

/// The [`Predictor`] methods a wrapper around `self.inner` passes through unchanged.
macro_rules! pass_through_to_inner {
    () => {
        fn name(&self) -> &'static str {
            self.inner.name()
        }

        fn estimates(&self) -> Estimates {
            self.inner.estimates()
        }

        fn sample_period_s(&self) -> Option<f64> {
            self.inner.sample_period_s()
        }
    };
}

pub mod after_training;
pub mod arx;
pub mod auto;
pub mod constant;
pub mod ensemble;
pub mod following;
pub mod learned;
pub mod perfect;
pub mod prior_fallback;
pub mod sampled;
pub mod switched_arx;
pub mod switched_greybox;
pub mod truck_prior;

use std::sync::Arc;

use crate::control::ControllerKind;
use crate::road::Road;

pub use after_training::AfterTraining;
pub use arx::ArxPredictor;
pub use auto::AutoPredictor;
pub use constant::ConstantSpeed;
pub use ensemble::EnsemblePredictor;
pub use learned::LearnedMap;
pub use perfect::PerfectInformation;
pub use prior_fallback::PriorFallback;
pub use sampled::SampledEvery;
pub use switched_arx::SwitchedArx;
pub use switched_greybox::SwitchedGreybox;
pub use truck_prior::TruckPrior;

/// One sample of the leader as the observer sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Time [s].
    pub t: f64,
    /// Estimated leader position along the road [m] (own GPS position + radar gap + lengths).
    pub s: f64,
    /// Measured leader speed [m/s] (own speed + radar relative speed).
    pub v: f64,
}

/// Samples of the local line that takes the radar noise off the current speed: 5 s of an
/// acceleration of at most a few tenths of m/s^2, over which a line is a good local model.
pub const CURRENT_SPEED_SAMPLES: usize = 5;

/// The speed now with the radar noise reduced: the least-squares line through the newest
/// [`CURRENT_SPEED_SAMPLES`] of the samples `(t, v)`, oldest first, at the newest time (a plain
/// mean would lag an accelerating leader by half its span); the newest speed with fewer than 3,
/// None without any.
pub fn current_speed<I>(oldest_first: I) -> Option<f64>
where
    I: DoubleEndedIterator<Item = (f64, f64)> + Clone,
{
    let (t_last, v_last) = oldest_first.clone().next_back()?;
    let newest = oldest_first.rev().take(CURRENT_SPEED_SAMPLES);
    if newest.clone().count() < 3 {
        return Some(v_last);
    }
    let line = crate::sysid::stats::LsLine::fit(newest.map(|(t, v)| (t - t_last, v)))?;
    Some(line.at(0.0))
}

impl Observation {
    /// Whether time, position and speed are all finite (a predictor ignores any other sample).
    pub fn is_finite(&self) -> bool {
        self.t.is_finite() && self.s.is_finite() && self.v.is_finite()
    }

    /// The leader as the radar and GPS show it at `t`: position = own position + radar gap +
    /// `leader_length_m` (positions are front bumpers; 0 makes the position difference the gap),
    /// speed = own speed + relative speed (never negative). None without a finite radar target.
    pub fn from_radar(
        t: f64,
        gps: &crate::sensor::GpsReading,
        radar: &crate::sensor::RadarReading,
        leader_length_m: f64,
    ) -> Option<Observation> {
        (radar.target_present && radar.gap_m.is_finite() && radar.relative_speed_mps.is_finite())
            .then(|| Observation {
                t,
                s: gps.position_m + radar.gap_m + leader_length_m,
                v: (gps.speed_mps + radar.relative_speed_mps).max(0.0),
            })
    }
}

/// A predicted leader trajectory on a uniform time grid; element 0 is "now".
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub s: Vec<f64>,
    pub v: Vec<f64>,
    /// Standard deviation of the speed error at each point [m/s], where the predictor tracks
    /// its errors (`auto`); readers of t/s/v alone (the MPC) may ignore it.
    pub std: Option<Vec<f64>>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Speed at time `t` by linear interpolation (clamped to the horizon).
    pub fn speed_at(&self, t: f64) -> f64 {
        interp(&self.t, &self.v, t)
    }

    pub fn position_at(&self, t: f64) -> f64 {
        interp(&self.t, &self.s, t)
    }

    /// Integrates a speed sequence along the road: `v[k]` at `t0 + k dt`, trapezoidal positions.
    pub fn from_speeds(t0: f64, s0: f64, dt: f64, v: Vec<f64>) -> Trajectory {
        let n = v.len();
        let mut s = Vec::with_capacity(n);
        let mut pos = s0;
        for k in 0..n {
            if k > 0 {
                pos += 0.5 * (v[k - 1] + v[k]) * dt;
            }
            s.push(pos);
        }
        Trajectory {
            t: (0..n).map(|k| t0 + k as f64 * dt).collect(),
            s,
            v,
            std: None,
        }
    }
}

/// Linear interpolation of `y(x)` at `at` (`x` sorted), held at the ends.
pub(crate) fn interp(x: &[f64], y: &[f64], at: f64) -> f64 {
    if let Some(end) = outside(x, y, at) {
        return end;
    }
    let i = x.partition_point(|&q| q <= at);
    let w = (at - x[i - 1]) / (x[i] - x[i - 1]);
    y[i - 1] + w * (y[i] - y[i - 1])
}

/// [`interp`]'s value where `at` is not strictly inside `x`: NaN for no data, else the end held.
fn outside(x: &[f64], y: &[f64], at: f64) -> Option<f64> {
    match (x.first(), x.last()) {
        (None, _) | (_, None) => Some(f64::NAN),
        (Some(&first), _) if at <= first => Some(y[0]),
        (_, Some(&last)) if at >= last => Some(y[y.len() - 1]),
        _ => None,
    }
}

/// [`interp`] for a run of nearby queries: it walks from the last query's interval instead of
/// searching the whole of `x` (the ensemble reads every candidate's run at each of its 151
/// steps, a few cells on from the last). Same result as [`interp`] for a sorted `x`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct InterpCursor {
    /// Index of the first `x` above the last query (as `partition_point` gives it).
    i: usize,
}

impl InterpCursor {
    pub(crate) fn at(&mut self, x: &[f64], y: &[f64], at: f64) -> f64 {
        if let Some(end) = outside(x, y, at) {
            return end;
        }
        // Here x[0] <= at < x[last]: the interval [x[i - 1], x[i]) holding `at` exists.
        let mut i = self.i.clamp(1, x.len() - 1);
        while x[i] <= at {
            i += 1;
        }
        while x[i - 1] > at {
            i -= 1;
        }
        self.i = i;
        let w = (at - x[i - 1]) / (x[i] - x[i - 1]);
        y[i - 1] + w * (y[i] - y[i - 1])
    }
}

/// Horizon of a prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Horizon {
    /// Length [s].
    pub length_s: f64,
    /// Step [s].
    pub dt: f64,
}

impl Default for Horizon {
    fn default() -> Self {
        Horizon {
            length_s: 150.0,
            dt: 1.0,
        }
    }
}

impl Horizon {
    /// Number of grid points including "now".
    pub fn points(&self) -> usize {
        (self.length_s / self.dt).round() as usize + 1
    }
}

/// Estimated controller settings of the leader, where a predictor has them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Estimates {
    pub v_cc: Option<f64>,
    pub v_dhsc: Option<f64>,
    pub controller: Option<ControllerKind>,
}

/// The common interface of every predictor.
pub trait Predictor: Send {
    fn name(&self) -> &'static str;
    /// Feeds one sample. Samples arrive in increasing time.
    fn observe(&mut self, obs: &Observation);
    /// The predicted trajectory from the last observation over `horizon`.
    fn predict(&self, horizon: &Horizon) -> Trajectory;
    /// Whether the predictor has learned enough to be trusted (otherwise it predicts constant speed).
    fn is_trained(&self) -> bool;
    /// Estimated set speeds and controller kind, where known.
    fn estimates(&self) -> Estimates {
        Estimates::default()
    }
    /// The sample period the predictor's models are identified at [s], if it has one; faster
    /// observations must be thinned to it ([`make`] does, with [`SampledEvery`]).
    fn sample_period_s(&self) -> Option<f64> {
        None
    }
    /// Forget everything learned.
    fn reset(&mut self);
}

/// The road map every predictor integrates along.
pub type RoadMap = Arc<Road>;

/// Names accepted by [`make`].
pub const PREDICTOR_NAMES: [&str; 10] = [
    "constant",
    "arx",
    "learned",
    "switched_arx",
    "switched_greybox",
    "auto",
    "pooled",
    "ensemble",
    "classifier",
    "contextual",
];

/// Builds a predictor by name with its default configuration (`perfect` needs the true
/// trajectory and is built directly with [`PerfectInformation::new`]). A predictor with a sample
/// period sees one observation per period however often it is fed.
pub fn make(name: &str, road: Arc<Road>) -> Result<Box<dyn Predictor>, String> {
    build(name, road, None)
}

/// [`make`] for a follower that knows its own truck: until the predictor is trained, the
/// `prior` (a [`TruckPrior`] of the follower's truck) answers ([`PriorFallback`]); the ensembles
/// (`auto`, `ensemble`) also keep it as one more candidate of their mix, and answer with it
/// themselves before they have evidence.
pub fn make_with_prior(
    name: &str,
    road: Arc<Road>,
    prior: impl FnOnce() -> Box<dyn Predictor>,
) -> Result<Box<dyn Predictor>, String> {
    if matches!(name, "auto" | "pooled" | "ensemble" | "contextual") {
        build(name, road, Some(prior()))
    } else {
        let inner = build(name, road, None)?;
        if inner.is_trained() {
            // Trained before it has seen anything (constant speed): the prior would never answer.
            return Ok(inner);
        }
        Ok(Box::new(PriorFallback::new(
            inner,
            Box::new(SampledEvery::new(prior(), 1.0)),
        )))
    }
}

/// The predictor `name` of a follower made like `own` with the set speeds `own_speeds`: with its
/// [`TruckPrior`] ([`make_with_prior`]) or, for `UntrainedFallback::Constant`, as [`make`] builds it.
pub fn make_for_follower(
    name: &str,
    road: Arc<Road>,
    until_trained: prior_fallback::UntrainedFallback,
    own: &crate::vehicle::TruckParams,
    own_speeds: crate::control::SetSpeeds,
) -> Result<Box<dyn Predictor>, String> {
    match until_trained {
        prior_fallback::UntrainedFallback::Constant => make(name, road),
        prior_fallback::UntrainedFallback::TruckPrior => {
            let prior_road = road.clone();
            make_with_prior(name, road, || {
                Box::new(TruckPrior::new(prior_road, own, own_speeds))
            })
        }
    }
}

fn build(
    name: &str,
    road: Arc<Road>,
    prior: Option<Box<dyn Predictor>>,
) -> Result<Box<dyn Predictor>, String> {
    let with_prior = |e: EnsemblePredictor| match prior {
        Some(p) => e.with_prior(p),
        None => e,
    };
    let p: Box<dyn Predictor> = match name {
        "constant" => Box::new(ConstantSpeed::new()),
        "arx" => Box::new(ArxPredictor::new(road)),
        "learned" => Box::new(LearnedMap::new(road)),
        "switched_arx" => Box::new(SwitchedArx::new(road)),
        "switched_greybox" => Box::new(SwitchedGreybox::new(road)),
        // `auto` is the ensemble with its scores kept per road context (level, climb, descent
        // ahead), without its band behind leaders the classifier recognises (issue 11: the
        // classifier alone was up to 18 % worse than constant speed on held-out leaders).
        // `contextual` is the same under its name from before it became the default (session 17).
        "auto" | "contextual" => {
            let name = if name == "auto" { "auto" } else { "contextual" };
            Box::new(with_prior(
                EnsemblePredictor::auto(road).with_contexts().named_as(name),
            ))
        }
        // The default until session 17: `auto` with its scores pooled over the road contexts.
        "pooled" => Box::new(with_prior(EnsemblePredictor::auto(road).named_as("pooled"))),
        "ensemble" => Box::new(with_prior(EnsemblePredictor::new(road))),
        "classifier" => Box::new(AutoPredictor::new(road)),
        _ => {
            return Err(format!(
                "unknown predictor `{name}`; valid names: {}",
                PREDICTOR_NAMES.join(", ")
            ))
        }
    };
    Ok(match p.sample_period_s() {
        Some(period) => Box::new(SampledEvery::new(p, period)),
        None => p,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_current_speed_does_not_lag_an_accelerating_leader_and_averages_the_noise() {
        // 0.3 m/s^2 from 20 m/s, 1 s samples: the line through the newest five ends on the
        // newest speed, where their mean lags it by 2 s (0.6 m/s).
        let obs: Vec<Observation> = (0..8)
            .map(|k| Observation {
                t: k as f64,
                s: 0.0,
                v: 20.0 + 0.3 * k as f64,
            })
            .collect();
        let v = current_speed(obs.iter().map(|o| (o.t, o.v))).unwrap();
        assert!((v - obs[7].v).abs() < 1e-9, "{v}");
        // Alternating +-0.1 m/s of noise on a level speed: the line's end is 0.02 m/s off, where
        // the newest sample alone is 0.1 m/s off.
        let noisy: Vec<Observation> = (0..8)
            .map(|k| Observation {
                t: k as f64,
                s: 0.0,
                v: 22.0 + if k % 2 == 0 { 0.1 } else { -0.1 },
            })
            .collect();
        assert!((current_speed(noisy.iter().map(|o| (o.t, o.v))).unwrap() - 22.0).abs() < 0.05);
        // Fewer than three samples: the newest; none: none.
        assert_eq!(
            current_speed(obs[..2].iter().map(|o| (o.t, o.v))),
            Some(obs[1].v)
        );
        assert_eq!(current_speed(std::iter::empty()), None);
    }

    /// The cursor walks to the interval a binary search finds, whichever way the queries move
    /// (the ensemble's Euler query can lie ahead of the next step's), repeated knots included.
    #[test]
    fn the_interp_cursor_gives_what_interp_gives() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut x = vec![0.0];
        for _ in 0..200 {
            let dx: f64 = if rng.gen_bool(0.05) {
                0.0
            } else {
                rng.gen_range(0.1..30.0)
            };
            x.push(x[x.len() - 1] + dx);
        }
        let y: Vec<f64> = x.iter().map(|_| rng.gen_range(10.0..30.0)).collect();
        let mut cursor = InterpCursor::default();
        let mut at = -5.0;
        for _ in 0..2000 {
            at += rng.gen_range(-40.0..60.0);
            assert_eq!(
                cursor.at(&x, &y, at).to_bits(),
                interp(&x, &y, at).to_bits(),
                "at {at}"
            );
        }
        assert!(at > x[x.len() - 1], "the queries ran past the end");
        assert!(InterpCursor::default().at(&[], &[], 1.0).is_nan());
    }
}
