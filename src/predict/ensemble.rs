//! `ensemble`: an online selector over every predictor, constant speed included. Each candidate's
//! predictions are scored at several horizons (10/30/60/100/150 s) against the speeds later
//! observed, with exponential forgetting; the prediction mixes the candidates per horizon with
//! weights falling steeply with their recent squared errors, among those no worse than constant
//! speed. Without evidence it predicts constant speed, so it can never be much worse than it.
//! The tracked errors give each point of the prediction a standard deviation (`Trajectory::std`).
//! As `auto` it gives none where the classifier below has recognised one of our own controllers
//! (decisive evidence, that controller's predictor trained and holding the mix): there it
//! predicts what the classifier would, which gives no band, and the MPC's band shrink (`[mpc]
//! band_shrink`) cost 0.04-0.08 % fuel behind our own leaders (long_haul_lacc fraction of
//! perfect 0.76 against 0.81).
//!
//! It also names the controller it believes drives the leader (thesis section 7.2), from the
//! CC predictor ([`SwitchedArx`]) and the LACC predictor ([`SwitchedGreybox`]). Evidence, in order
//! of weight:
//! 1. The pattern that tells the controllers apart (section 2.4): an LACC coasts into a speed dip
//!    *before* a downhill, a CC only rises above v_CC on it. The grey-box predictor records every
//!    downhill profile with its dip and learns the start rule that explains the dips best; "no
//!    look-ahead" winning means CC.
//! 2. Until a downhill has been seen, the recent prediction error of both predictors over the
//!    last minute of checked predictions (the thesis' suggestion); CC is the prior.

use std::cell::OnceCell;

use super::auto::ControllerChecks;
use super::switched_greybox::self_check::DuePoints;
use super::{
    Estimates, Horizon, InterpCursor, LearnedMap, Observation, Predictor, RoadMap, SwitchedArx,
    SwitchedGreybox, Trajectory,
};
use crate::control::ControllerKind;

/// Candidates of the mix, in this order: constant speed, the CC predictor, the LACC
/// predictor, the learned map, and (where the follower knows its own truck,
/// [`EnsemblePredictor::with_prior`]) the truck prior.
pub const CANDIDATES: [&str; 5] = [
    "constant",
    "switched_arx",
    "switched_greybox",
    "learned",
    "truck_prior",
];
/// Index of the truck prior among the candidates.
const PRIOR: usize = 4;
const N: usize = CANDIDATES.len();
/// Horizons the candidates are scored at [s].
pub const SCORED_HORIZONS_S: [f64; 5] = [10.0, 30.0, 60.0, 100.0, 150.0];
const H: usize = SCORED_HORIZONS_S.len();
/// A scored prediction is issued this often [s].
const SCORE_EVERY_S: f64 = 10.0;
/// Forgetting time constants of the two memories of the scores [s]. The long one spans a few
/// hills; the short one (about fifteen checks) lets a candidate that has just learned its leader
/// (the grey box after its first coasting dips) win at once, instead of carrying the errors of
/// its untrained past for ten minutes: behind our LACC that past cost the mix 0.45 against the
/// grey box's 0.21 m/s RMSE.
const LONG_TAU_S: f64 = 600.0;
const SHORT_TAU_S: f64 = 150.0;
/// Scored points (forgotten alike) needed at a horizon before anything but constant speed is
/// used there: two minutes of checks.
const MIN_EVIDENCE: f64 = 12.0;
/// Weights fall with the mean squared error to this power: near a pick of the best, but two
/// similar candidates share.
const MIX_POWER: i32 = 4;
/// Smallest share of the mix a candidate keeps.
const MIN_SHARE: f64 = 0.1;
/// The grey box, where the leader shows the look-ahead pattern, is weighed as if its mean squared error were this
/// fraction of what was scored: another candidate takes over only with clearly smaller errors.
/// The scores are those of the candidates' past selves, and a thesis predictor keeps learning its
/// leader (the grey box refits at every new downhill dip), so behind our LACC the learned map
/// kept half the mix at 60-150 s for ten minutes after training with scores from before the grey
/// box had learned (compare: fraction of perfect 0.69 against the classifier's 0.72).
const BELIEF_ERROR_FACTOR: f64 = 0.5;

/// Road contexts the scores are also kept under: the road from where a prediction starts to
/// where the leader is: level (0), with a climb steeper than the thesis' alpha_up (1), or with a
/// descent steeper than alpha_down (2; it takes precedence). A candidate that predicts the dips
/// before downhills or the slowing up climbs is then weighed by its errors where those happen,
/// not diluted by the level stretches where constant speed is as good.
const CONTEXTS: usize = 3;

fn context((lo, hi): (f64, f64)) -> usize {
    if lo < super::switched_arx::ALPHA_DOWN {
        2
    } else if hi > super::switched_arx::ALPHA_UP {
        1
    } else {
        0
    }
}

/// Exponentially forgotten squared errors of every candidate at every scored horizon, with a
/// long and a short memory.
#[derive(Debug, Clone, Copy, Default)]
struct Scores {
    /// Per memory (long, short), horizon and candidate.
    sse: [[[f64; N]; H]; 2],
    weight: [[f64; H]; 2],
    last_t: f64,
}

impl Scores {
    fn forget_until(&mut self, t: f64) {
        for (m, tau) in [LONG_TAU_S, SHORT_TAU_S].into_iter().enumerate() {
            let f = (-(t - self.last_t).max(0.0) / tau).exp();
            for h in 0..H {
                self.weight[m][h] *= f;
                for c in 0..N {
                    self.sse[m][h][c] *= f;
                }
            }
        }
        self.last_t = t;
    }

    /// Adds a matured point at horizon `h`: the candidates' predicted speeds and the observed one.
    fn add(&mut self, h: usize, predicted: &[f64; N], observed: f64) {
        for m in 0..2 {
            for (sse, vc) in self.sse[m][h].iter_mut().zip(predicted) {
                *sse += (vc - observed).powi(2);
            }
            self.weight[m][h] += 1.0;
        }
    }

    /// Whether horizon `h` has the evidence to choose anything but constant speed.
    fn has_evidence(&self, h: usize) -> bool {
        self.weight[0][h] >= MIN_EVIDENCE
    }

    /// Each candidate's mean squared error at horizon `h`: the smaller of the two memories' (the
    /// short one only once it holds `MIN_EVIDENCE` points itself).
    fn mse(&self, h: usize) -> [f64; N] {
        let long = self.sse[0][h].map(|e| e / self.weight[0][h]);
        if self.weight[1][h] < MIN_EVIDENCE {
            return long.map(|e| e + 1e-6);
        }
        std::array::from_fn(|c| long[c].min(self.sse[1][h][c] / self.weight[1][h]) + 1e-6)
    }

    /// Mixing weights at horizon `h` and the mean squared error they imply (the weighted mean of
    /// the candidates' errors, an upper bound of the mix's own).
    /// `believed` is the candidate built for the controller the classifier believes drives the
    /// leader, where the evidence is decisive: its error counts [`BELIEF_ERROR_FACTOR`] times in the weights (never in the
    /// comparison with constant speed).
    /// Candidates not `present` (no truck prior given) never share the mix.
    fn mix(&self, h: usize, believed: Option<usize>, present: [bool; N]) -> ([f64; N], f64) {
        let mut w = [0.0; N];
        if !self.has_evidence(h) {
            w[0] = 1.0;
            return (w, f64::NAN);
        }
        let mse = self.mse(h);
        let mut total = 0.0;
        for c in 0..N {
            if present[c] && mse[c] <= mse[0] {
                let prior = if Some(c) == believed {
                    BELIEF_ERROR_FACTOR
                } else {
                    1.0
                };
                w[c] = (prior * mse[c]).powi(-MIX_POWER);
                total += w[c];
            }
        }
        // Candidates below MIN_SHARE are dropped (and not run): they would move the mix little.
        for wc in w.iter_mut() {
            if *wc < MIN_SHARE * total {
                *wc = 0.0;
            }
        }
        let total: f64 = w.iter().sum();
        let mut mixed = 0.0;
        for c in 0..N {
            w[c] /= total;
            mixed += w[c] * mse[c];
        }
        (w, mixed)
    }
}

/// Share of the mix at every scored horizon the believed candidate needs for `auto` to drop
/// the band: behind PI and human zoo leaders that the classifier calls CC, the learned map shares
/// the mix, and without their band the follower burned more than with constant speed.
const RECOGNISED_SHARE: f64 = 0.9;

/// Lead time over which constant speed's share fades out past the longest scored horizon [s].
/// Constant speed's error keeps growing with the lead time (to twice the variance of the
/// speed, where the leader has forgotten where it was), while a model that follows the road
/// keeps its error: beyond the horizons scored, the evidence for constant speed runs out, and
/// a long free run (thesis mode) mixed with it stays near the last measured speed.
const CONSTANT_FADE_S: f64 = 150.0;

/// `w` at lead time `tau` past the longest scored horizon: constant speed's share falls
/// linearly to 0 over [`CONSTANT_FADE_S`] and goes to the other candidates in proportion to
/// theirs; without other candidates constant speed keeps it all.
fn fade_out_constant(mut w: [f64; N], tau: f64) -> [f64; N] {
    let others: f64 = w[1..].iter().sum();
    if others <= 0.0 {
        return w;
    }
    let past = tau - SCORED_HORIZONS_S[H - 1];
    let keep = (1.0 - past / CONSTANT_FADE_S).clamp(0.0, 1.0);
    let moved = w[0] * (1.0 - keep);
    w[0] -= moved;
    for wc in w[1..].iter_mut() {
        *wc += moved * *wc / others;
    }
    w
}

/// `w` with the shares of the candidates not trained (which predict constant speed) given to
/// constant speed: the same prediction within the scored horizons, but past them constant's
/// share fades out ([`fade_out_constant`]) while an untrained copy of it would keep its share
/// of a long free run (on most held-out zoo logs the thesis predictors are untrained at the
/// split and held half of it at the last measured speed).
fn untrained_to_constant(mut w: [f64; N], trained: [bool; N]) -> [f64; N] {
    for c in 1..N {
        if !trained[c] {
            w[0] += w[c];
            w[c] = 0.0;
        }
    }
    w
}

/// The mixing weights and standard deviation of every step of a prediction: one set, or one mix
/// per road context ([`CONTEXTS`]), read at the step's lead time in the context of the road the
/// mix has reached.
enum StepWeights<'a> {
    /// Each step's weights and standard deviation.
    Pooled(&'a [([f64; N], f64)]),
    ByContext {
        steps: usize,
        mixes: &'a [Mixes; CONTEXTS],
        road: &'a RoadMap,
    },
}

/// The road context ([`context`]) of the road from `s0` to a position, found by walking the
/// bins once: the context only rises (level, climb, descent) as the road grows, so it is fixed
/// by where the first climb and the first descent start.
struct ContextAlong<I: Iterator<Item = (f64, f64)>> {
    bins: std::iter::Peekable<I>,
    first_climb: Option<f64>,
    first_descent: Option<f64>,
}

impl<I: Iterator<Item = (f64, f64)>> ContextAlong<I> {
    fn new(bins: I) -> Self {
        let mut bins = bins.peekable();
        // The first bin (holding s0) is on every path, wherever it starts.
        let first = bins.next();
        let mut along = ContextAlong {
            bins,
            first_climb: None,
            first_descent: None,
        };
        if let Some((_, angle)) = first {
            along.passes(f64::NEG_INFINITY, angle);
        }
        along
    }

    fn passes(&mut self, start: f64, angle: f64) {
        let ctx = context((angle, angle));
        if ctx == 2 && self.first_descent.is_none() {
            self.first_descent = Some(start);
        }
        if ctx == 1 && self.first_climb.is_none() {
            self.first_climb = Some(start);
        }
    }

    /// The context of the road from `s0` to `s` (`s` >= `s0`).
    fn at(&mut self, s: f64) -> usize {
        while self.first_descent.is_none() {
            let Some((start, angle)) = self.bins.next_if(|&(start, _)| start <= s) else {
                break;
            };
            self.passes(start, angle);
        }
        if self.first_descent.is_some_and(|d| s >= d) {
            2
        } else if self.first_climb.is_some_and(|c| s >= c) {
            1
        } else {
            0
        }
    }
}

/// The candidates' runs mixed where they are on the road: at each step `k` (of `dt`) the mix
/// takes every run's speed at the mix's own position, weighted by the step's weights, and
/// integrates it (Heun: the speed at the Euler position, then the trapezoid). `run(c)` gives
/// candidate `c`'s run; it is asked only once a step weighs `c`, so a candidate wanted only by
/// contexts the road ahead never reaches is never simulated.
fn mix_by_position(
    run: impl Fn(usize) -> Option<Trajectory>,
    weights: StepWeights,
    t0: f64,
    s0: f64,
    dt: f64,
) -> Trajectory {
    let n = match weights {
        StepWeights::Pooled(w) => w.len(),
        StepWeights::ByContext { steps, .. } => steps,
    };
    let runs: [OnceCell<Option<Trajectory>>; N] = Default::default();
    let mut cursors = [InterpCursor::default(); N];
    let mut along = match weights {
        StepWeights::Pooled(_) => None,
        StepWeights::ByContext { road, .. } => Some(ContextAlong::new(road.angles_from(s0))),
    };
    // The furthest position the mix has committed to: the road passed is in every context after.
    let mut passed_s = s0;
    let mut mixed_at = |k: usize, s: f64, passed_s: f64| {
        let (w, sd) = match weights {
            StepWeights::Pooled(w) => w[k],
            StepWeights::ByContext { mixes, .. } => {
                let ctx = along.as_mut().map_or(0, |a| a.at(s.max(passed_s)));
                EnsemblePredictor::mix_at(&mixes[ctx], k as f64 * dt)
            }
        };
        let v = (0..N)
            .filter(|&c| w[c] > 0.0)
            .filter_map(|c| {
                let cursor = &mut cursors[c];
                runs[c]
                    .get_or_init(|| run(c))
                    .as_ref()
                    .map(|r| w[c] * cursor.at(&r.s, &r.v, s))
            })
            .sum::<f64>()
            .max(0.0);
        (v, sd)
    };
    let mut out = Trajectory {
        t: (0..n).map(|k| t0 + k as f64 * dt).collect(),
        s: Vec::with_capacity(n),
        v: Vec::with_capacity(n),
        std: None,
    };
    let mut std = Vec::with_capacity(n);
    if n == 0 {
        return out;
    }
    let (mut s, (mut v, mut sd)) = (s0, mixed_at(0, s0, passed_s));
    for k in 0..n {
        out.s.push(s);
        out.v.push(v);
        std.push(sd);
        if k + 1 < n {
            let (next, next_sd) = mixed_at(k + 1, s + v * dt, passed_s);
            s += 0.5 * (v + next) * dt;
            (v, sd) = (next, next_sd);
            passed_s = s.max(passed_s);
        }
    }
    out.std = Some(std);
    out
}

/// A mix (weights and the standard deviation of its error) at every scored horizon (the square
/// roots taken once, not at each of a prediction's 151 steps).
type Mixes = [([f64; N], f64); H];

pub struct EnsemblePredictor {
    /// `ensemble` (or another name given with [`EnsemblePredictor::named`]).
    name: &'static str,
    cc: Box<dyn Predictor>,
    lacc: SwitchedGreybox,
    learned: LearnedMap,
    /// The truck prior (`truck_prior`), where the follower's own truck is known.
    prior: Option<Box<dyn Predictor>>,
    last: Option<Observation>,
    scores: Scores,
    /// The scores per road context ([`CONTEXTS`]), where the mix weighs by context.
    by_context: Option<[Scores; CONTEXTS]>,
    road: RoadMap,
    /// Candidates' predicted speeds and the position they were issued at, one queue per scored
    /// horizon.
    scored: [DuePoints<([f64; N], f64)>; H],
    next_score_t: f64,
    /// Which of the CC and LACC predictors was checked more accurate.
    checks: ControllerChecks,
    belief: Option<ControllerKind>,
    /// Whether the band is dropped where the classifier recognises the leader (`auto`).
    no_band_when_recognised: bool,
}

impl EnsemblePredictor {
    pub fn new(road: RoadMap) -> Self {
        Self::named("ensemble", road)
    }

    /// The ensemble under another predictor name.
    pub fn named(name: &'static str, road: RoadMap) -> Self {
        EnsemblePredictor {
            name,
            cc: Box::new(SwitchedArx::new(road.clone())),
            lacc: SwitchedGreybox::new(road.clone()),
            learned: LearnedMap::new(road.clone()),
            prior: None,
            last: None,
            scores: Scores::default(),
            by_context: None,
            road,
            scored: Default::default(),
            next_score_t: f64::NEG_INFINITY,
            checks: ControllerChecks::default(),
            belief: None,
            no_band_when_recognised: false,
        }
    }

    /// `auto`: the ensemble without its band behind a leader the classifier recognises.
    pub fn auto(road: RoadMap) -> Self {
        EnsemblePredictor {
            no_band_when_recognised: true,
            ..Self::named("auto", road)
        }
    }

    /// The ensemble with `prior` as one more candidate, scored like the others. Why: behind an
    /// LACC (SUMO hilly20, seed 1) the mix had evidence at 330 s, long before the grey box was
    /// trusted (740 s), and predicted the leader's coasting dips at constant speed; a prior
    /// that knows look-ahead coasting ([`super::TruckPrior`]) predicts them from the start.
    pub fn with_prior(mut self, prior: Box<dyn Predictor>) -> Self {
        self.prior = Some(prior);
        self
    }

    /// The same predictor under another name.
    pub fn named_as(mut self, name: &'static str) -> Self {
        self.name = name;
        self
    }

    /// Weighs the candidates by their scores in the road context ([`CONTEXTS`]) of each
    /// predicted point, where that context has the evidence (else by all scores). Why: behind
    /// the zoo's other designs the pooled scores let the candidate best on the level stretches
    /// (most of the road) hold the mix up climbs and down descents where it fails; `study
    /// generalization --predictors pooled,auto` on the tune part, other designs: thesis
    /// NRMSE median 0.498 -> 0.595 (`auto` since session 17). Each point's band is its
    /// context's too (the errors up a climb or down a descent are not those of the level road):
    /// on the tune part, other designs, within 2 std 91 -> 93 % (Gaussian errors: 95 %).
    pub fn with_contexts(mut self) -> Self {
        self.by_context = Some(Default::default());
        self
    }

    /// The controller currently believed to drive the leader.
    pub fn controller(&self) -> ControllerKind {
        self.belief.unwrap_or(ControllerKind::Cc)
    }

    fn candidate(&self, c: usize) -> Option<&dyn Predictor> {
        match c {
            1 => Some(self.cc.as_ref()),
            2 => Some(&self.lacc),
            3 => Some(&self.learned),
            PRIOR => self.prior.as_deref(),
            _ => None,
        }
    }

    /// Which candidates exist: all but the truck prior where none was given.
    fn present(&self) -> [bool; N] {
        std::array::from_fn(|c| c != PRIOR || self.prior.is_some())
    }

    /// Every candidate's speed at `len` points `dt` apart from now (constant: the last
    /// measurement), only for those `wanted`.
    fn candidate_speeds(
        &self,
        obs: &Observation,
        horizon: &Horizon,
        wanted: [bool; N],
    ) -> [Option<Vec<f64>>; N] {
        let n = horizon.points();
        std::array::from_fn(|c| {
            if !wanted[c] || !self.present()[c] {
                return None;
            }
            let mut v = match self.candidate(c) {
                None => vec![obs.v.max(0.0); n],
                Some(p) => p.predict(horizon).v,
            };
            let last = v.last().copied().unwrap_or(obs.v);
            v.resize(n, last);
            Some(v)
        })
    }

    /// Scores matured points and, every [`SCORE_EVERY_S`], issues new ones.
    fn score(&mut self, obs: &Observation) {
        self.scores.forget_until(obs.t);
        if let Some(by) = self.by_context.as_mut() {
            by.iter_mut().for_each(|sc| sc.forget_until(obs.t));
        }
        let scores = &mut self.scores;
        let mut by_context = self.by_context.as_mut();
        let road = &self.road;
        for (h, due) in self.scored.iter_mut().enumerate() {
            due.mature(obs.t, |(v, s_issued)| {
                scores.add(h, &v, obs.v);
                if let Some(by) = by_context.as_deref_mut() {
                    let ctx = context(road.angle_range(s_issued.min(obs.s), obs.s));
                    by[ctx].add(h, &v, obs.v);
                }
            });
        }
        if obs.t < self.next_score_t {
            return;
        }
        self.next_score_t = obs.t + SCORE_EVERY_S;
        let horizon = Horizon {
            length_s: SCORED_HORIZONS_S[H - 1],
            dt: SCORE_EVERY_S,
        };
        let speeds = self.candidate_speeds(obs, &horizon, [true; N]);
        for (h, &lead) in SCORED_HORIZONS_S.iter().enumerate() {
            let k = (lead / horizon.dt).round() as usize;
            let at: [f64; N] = std::array::from_fn(|c| speeds[c].as_ref().map_or(obs.v, |v| v[k]));
            self.scored[h].push(obs.t + lead, (at, obs.s));
        }
    }

    /// Mixing weights and standard deviation at lead time `tau` [s], interpolated between the
    /// scored horizons (the std grows from 0 now to its value at the first scored horizon).
    fn mix_at(mixes: &Mixes, tau: f64) -> ([f64; N], f64) {
        let i = SCORED_HORIZONS_S.partition_point(|&x| x < tau);
        if i == 0 {
            let (w, sd) = mixes[0];
            return (w, (tau / SCORED_HORIZONS_S[0]) * sd);
        }
        if i == H {
            let (w, sd) = mixes[H - 1];
            return (fade_out_constant(w, tau), sd);
        }
        let (a, b) = (SCORED_HORIZONS_S[i - 1], SCORED_HORIZONS_S[i]);
        let x = (tau - a) / (b - a);
        let (wa, sa) = mixes[i - 1];
        let (wb, sb) = mixes[i];
        (
            std::array::from_fn(|c| (1.0 - x) * wa[c] + x * wb[c]),
            ((1.0 - x) * sa + x * sb),
        )
    }

    /// The mixing weights of every candidate at every scored horizon (constant only without
    /// evidence).
    pub fn weights(&self) -> [[f64; N]; H] {
        let trained = self.trained();
        let present = self.present();
        std::array::from_fn(|h| {
            untrained_to_constant(
                self.scores.mix(h, self.believed_candidate(), present).0,
                trained,
            )
        })
    }

    /// Which candidates are trained (constant speed always is, an absent one never).
    fn trained(&self) -> [bool; N] {
        std::array::from_fn(|c| match self.candidate(c) {
            Some(p) => p.is_trained(),
            None => c == 0,
        })
    }

    /// The candidate built for the controller the classifier believes in, where the evidence
    /// is decisive and that candidate has learned its leader: the grey box where the leader
    /// coasts into dips before downhills and the grey box has fitted the rule that starts them;
    /// the switched ARX where the downhills came without dips and it is trained (an untrained
    /// candidate predicts constant speed, which must not be favoured).
    fn believed_candidate(&self) -> Option<usize> {
        let m = self.lacc.model()?;
        m.coast?;
        match self.belief? {
            ControllerKind::Lacc => (m.rule != super::switched_greybox::StartRule::None
                && self.lacc.is_trained())
            .then_some(2),
            ControllerKind::Cc => (m.rule == super::switched_greybox::StartRule::None
                && self.cc.is_trained())
            .then_some(1),
        }
    }

    fn classify(&self) -> Option<ControllerKind> {
        super::auto::classify(&self.lacc, &self.checks.errors)
    }
}

impl Predictor for EnsemblePredictor {
    fn name(&self) -> &'static str {
        self.name
    }

    fn observe(&mut self, obs: &Observation) {
        if !obs.is_finite() {
            return;
        }
        self.last = Some(*obs);
        self.cc.observe(obs);
        self.lacc.observe(obs);
        self.learned.observe(obs);
        if let Some(p) = self.prior.as_mut() {
            p.observe(obs);
        }
        self.score(obs);
        self.checks.observe(obs, self.cc.as_ref(), &self.lacc);
        self.belief = self.classify();
    }

    /// The candidates are mixed where they are on the road, not at the same time: their free
    /// runs drift apart in position (by kilometres over a thesis-mode test period), and speeds
    /// mixed at one time would average one candidate's climb with another's level road. At
    /// each step the mixed trajectory takes every candidate's speed at the mix's own position.
    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some(obs) = self.last else {
            return Trajectory::default();
        };
        // Before any evidence the prior answers, as `PriorFallback` has it for other predictors.
        if let Some(prior) = self.prior.as_ref().filter(|_| !self.is_trained()) {
            return prior.predict(horizon);
        }
        let believed = self.believed_candidate();
        let trained = self.trained();
        let present = self.present();
        let mixes: Mixes = std::array::from_fn(|h| {
            let (w, mse) = self.scores.mix(h, believed, present);
            (untrained_to_constant(w, trained), mse.sqrt())
        });
        let n = horizon.points();
        // Per context, its own mix at the horizons where it has the evidence, else the pooled.
        let by_context: Option<[Mixes; CONTEXTS]> = self.by_context.map(|by| {
            std::array::from_fn(|ctx| {
                std::array::from_fn(|h| {
                    if by[ctx].has_evidence(h) {
                        let (w, mse) = by[ctx].mix(h, believed, present);
                        (untrained_to_constant(w, trained), mse.sqrt())
                    } else {
                        mixes[h]
                    }
                })
            })
        });
        let run = |c: usize| {
            Some(match self.candidate(c) {
                None => super::ConstantSpeed::from_observation(&obs, horizon),
                Some(p) => p.predict(horizon),
            })
            .filter(|run| !run.is_empty())
        };
        let mut out = match &by_context {
            Some(by) => {
                let weights = StepWeights::ByContext {
                    steps: n,
                    mixes: by,
                    road: &self.road,
                };
                mix_by_position(run, weights, obs.t, obs.s, horizon.dt)
            }
            None => {
                let at: Vec<([f64; N], f64)> = (0..n)
                    .map(|k| Self::mix_at(&mixes, k as f64 * horizon.dt))
                    .collect();
                mix_by_position(run, StepWeights::Pooled(&at), obs.t, obs.s, horizon.dt)
            }
        };
        // Recognised: the classifier's evidence is decisive, its candidate trained and holding
        // the mix at every scored horizon (the prediction is then the classifier's own).
        let recognised =
            believed.is_some_and(|b| mixes.iter().all(|(w, _)| w[b] >= RECOGNISED_SHARE));
        let banded = !(self.no_band_when_recognised && recognised);
        if !banded || !out.std.iter().flatten().all(|sd| sd.is_finite()) {
            out.std = None;
        }
        out
    }

    /// Trained once every scored horizon has the evidence to choose.
    fn is_trained(&self) -> bool {
        (0..H).all(|h| self.scores.has_evidence(h))
    }

    fn estimates(&self) -> Estimates {
        super::auto::believed_estimates(self.belief, self.cc.as_ref(), &self.lacc)
    }

    fn sample_period_s(&self) -> Option<f64> {
        [
            self.cc.sample_period_s(),
            self.lacc.sample_period_s(),
            self.learned.sample_period_s(),
            self.prior.as_ref().and_then(|p| p.sample_period_s()),
        ]
        .into_iter()
        .flatten()
        .reduce(f64::max)
    }

    fn reset(&mut self) {
        self.cc.reset();
        self.lacc.reset();
        self.learned.reset();
        if let Some(p) = self.prior.as_mut() {
            p.reset();
        }
        self.last = None;
        self.scores = Scores::default();
        if let Some(by) = self.by_context.as_mut() {
            *by = Default::default();
        }
        self.scored.iter_mut().for_each(DuePoints::clear);
        self.next_score_t = f64::NEG_INFINITY;
        self.checks = ControllerChecks::default();
        self.belief = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every candidate present (a truck prior given).
    const ALL: [bool; N] = [true; N];

    #[test]
    fn the_mix_is_constant_speed_without_evidence_and_never_takes_a_worse_candidate() {
        let mut s = Scores::default();
        // Not enough evidence: constant speed only, and no std.
        let (w, mse) = s.mix(0, None, ALL);
        assert_eq!(w, [1.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(mse.is_nan());
        // Candidates 1 and 3 better than constant, 2 slightly worse (it would keep a share).
        s.weight[0][0] = MIN_EVIDENCE;
        s.sse[0][0] = [4.0, 3.0, 4.05, 3.0, 5.0].map(|x| x * MIN_EVIDENCE);
        let (w, mse) = s.mix(0, None, ALL);
        assert_eq!(w[2], 0.0, "{w:?}");
        assert!(w[0] > 0.0 && w[0] < w[1], "{w:?}");
        assert!((w[1] - w[3]).abs() < 1e-12, "{w:?}");
        // The std implied is the weighted mean of the candidates' squared errors.
        let expected: f64 = (0..N)
            .map(|c| w[c] * (s.sse[0][0][c] / MIN_EVIDENCE + 1e-6))
            .sum();
        assert!((mse - expected).abs() < 1e-9, "{mse} vs {expected}");
        assert!(mse < 4.0);
    }

    #[test]
    fn a_candidate_that_has_just_learned_takes_the_mix_within_the_short_memory() {
        let mut s = Scores::default();
        // Ten minutes of checks (errors in m/s): the grey box (2) off by 1.5 for five minutes,
        // then exact; the learned map (3) off by 0.7 throughout; constant speed by 2.
        for k in 0..60 {
            s.forget_until(10.0 * k as f64);
            let grey = if k < 30 { 1.5 } else { 0.0 };
            s.add(0, &[2.0, 2.0, grey, 0.7, 2.0], 0.0);
        }
        // The long memory still ranks the learned map first (0.49 against about 0.38 * 2.25 =
        // 0.85 m^2/s^2); in the short one the grey box's past weighs e^-2 (0.30 m^2/s^2).
        let long_only = |c: usize| s.sse[0][0][c] / s.weight[0][0];
        assert!(long_only(2) > long_only(3), "{}", long_only(2));
        let (w, _) = s.mix(0, None, ALL);
        assert!(w[2] > 0.8 && w[2] > w[3], "{w:?}");
        // Without the short memory's evidence, the long memory decides.
        s.weight[1][0] = 0.0;
        let (w, _) = s.mix(0, None, ALL);
        assert!(w[3] > w[2], "{w:?}");
    }

    #[test]
    fn an_absent_truck_prior_never_shares_the_mix() {
        let mut s = Scores::default();
        s.weight[0][0] = MIN_EVIDENCE;
        // Scored like constant speed (no prediction: the measured speed), but better than it
        // would be a prior that is not there.
        s.sse[0][0] = [4.0, 3.0, 3.0, 3.0, 1.0].map(|x| x * MIN_EVIDENCE);
        let mut present = ALL;
        assert!(s.mix(0, None, present).0[PRIOR] > 0.5);
        present[PRIOR] = false;
        let (w, _) = s.mix(0, None, present);
        assert_eq!(w[PRIOR], 0.0, "{w:?}");
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn weights_and_std_are_interpolated_between_scored_horizons() {
        let mut mixes = [([1.0, 0.0, 0.0, 0.0, 0.0], 2.0); H];
        mixes[1] = ([0.0, 1.0, 0.0, 0.0, 0.0], 4.0);
        // Halfway between 10 s and 30 s: half of each, std halfway between 2 and 4 m/s.
        let (w, sd) = EnsemblePredictor::mix_at(&mixes, 20.0);
        assert!(
            (w[0] - 0.5).abs() < 1e-12 && (w[1] - 0.5).abs() < 1e-12,
            "{w:?}"
        );
        assert!((sd - 3.0).abs() < 1e-12);
        // Now the error is 0 and grows to the first scored horizon.
        assert_eq!(EnsemblePredictor::mix_at(&mixes, 0.0).1, 0.0);
        assert!((EnsemblePredictor::mix_at(&mixes, 5.0).1 - 1.0).abs() < 1e-12);
        // Past the longest scored horizon the last mix holds (constant speed alone).
        assert_eq!(
            EnsemblePredictor::mix_at(&mixes, 1e4),
            (mixes[H - 1].0, 2.0)
        );
    }

    #[test]
    fn candidates_are_mixed_at_the_same_place_not_at_the_same_time() {
        // Two runs that obey one speed law of the road, f(s) and f(s) + 2 m/s: after 1000 s
        // they are 2 km apart. Mixed half and half, the speed at every place is f(s) + 1.
        let f = |s: f64| 20.0 + 3.0 * (2.0 * std::f64::consts::PI * s / 3000.0).sin();
        let run = |offset: f64| {
            let mut r = Trajectory::default();
            let mut s = 0.0;
            // Longer than the mix: a mix ahead of a slower run's end would hold its last speed.
            for k in 0..=1500 {
                r.t.push(k as f64);
                r.s.push(s);
                r.v.push(f(s) + offset);
                for _ in 0..10 {
                    s += (f(s) + offset) * 0.1;
                }
            }
            r
        };
        let runs = [None, Some(run(0.0)), Some(run(2.0)), None, None];
        let weights = vec![([0.0, 0.5, 0.5, 0.0, 0.0], 0.0); 1001];
        let mixed = mix_by_position(
            |c| runs[c].clone(),
            StepWeights::Pooled(&weights),
            0.0,
            0.0,
            1.0,
        );
        // Tolerance: interpolating the runs linearly between their 1 s points (about 20 m
        // apart; f'' 20^2 / 8 is 0.01 m/s).
        for (s, v) in mixed.s.iter().zip(&mixed.v) {
            assert!(
                (v - (f(*s) + 1.0)).abs() < 0.05,
                "at {s} m: {v} vs {}",
                f(*s) + 1.0
            );
        }
    }

    #[test]
    fn a_descent_ahead_outranks_a_climb_and_the_thesis_thresholds_bound_level_road() {
        use super::super::switched_arx::{ALPHA_DOWN, ALPHA_UP};
        assert_eq!(context((ALPHA_DOWN, ALPHA_UP)), 0);
        assert_eq!(context((0.0, ALPHA_UP + 1e-4)), 1);
        assert_eq!(context((ALPHA_DOWN - 1e-4, ALPHA_UP + 1e-4)), 2);
    }

    #[test]
    fn with_contexts_the_mix_and_its_band_switch_once_its_path_reaches_a_descent() {
        // Level for 1 km, then 2 km at -3 %; candidate 1 runs at 20 m/s, candidate 2 at 10 m/s.
        let road = crate::road::RoadBuilder::new("down", 10.0)
            .flat(1000.0)
            .ramp(2000.0, -0.03)
            .build();
        let road: RoadMap = std::sync::Arc::new(road);
        let run = |v: f64| Trajectory {
            t: (0..=400).map(f64::from).collect(),
            s: (0..=400).map(|k| f64::from(k) * 20.0).collect(),
            v: vec![v; 401],
            std: None,
        };
        let runs = [None, Some(run(20.0)), Some(run(10.0)), None, None];
        let mut w = [[0.0; N]; CONTEXTS];
        w[0][1] = 1.0;
        w[1][1] = 1.0;
        w[2][2] = 1.0;
        // The descent's mix was scored with a 3 m/s error, the others with 1 m/s.
        let sd = [1.0, 1.0, 3.0];
        let mixes: [Mixes; CONTEXTS] = std::array::from_fn(|c| [(w[c], sd[c]); H]);
        let weights = StepWeights::ByContext {
            steps: 151,
            mixes: &mixes,
            road: &road,
        };
        let mixed = mix_by_position(|c| runs[c].clone(), weights, 0.0, 0.0, 1.0);
        let std = mixed.std.as_ref().expect("a band");
        for (k, (s, v)) in mixed.s.iter().zip(&mixed.v).enumerate() {
            // The Heun step looks one 20 m step ahead: the switch is within a step of 1000 m
            // (weights interpolated between equal horizons: exact to rounding). Each point's
            // band is its context's (from the first scored horizon on; before it grows to it).
            let lead = k as f64;
            if *s < 980.0 {
                assert!((v - 20.0).abs() < 1e-9, "at {s} m: {v}");
                if lead >= SCORED_HORIZONS_S[0] {
                    assert!((std[k] - 1.0).abs() < 1e-9, "at {s} m: {}", std[k]);
                }
            } else if *s > 1020.0 {
                assert!((v - 10.0).abs() < 1e-9, "at {s} m: {v}");
                assert!((std[k] - 3.0).abs() < 1e-9, "at {s} m: {}", std[k]);
            }
        }
        // Pooled, the level context's weights hold everywhere.
        let pooled = vec![(w[0], 0.0); 151];
        let weights = StepWeights::Pooled(&pooled);
        let level = mix_by_position(|c| runs[c].clone(), weights, 0.0, 0.0, 1.0);
        assert!(level.v.iter().all(|&v| v == 20.0));
    }

    #[test]
    fn the_context_walk_is_the_context_of_the_angle_range_from_the_start() {
        // Rolling road: level, climbs of 0.3-1.5 % and descents of -0.5 to -2 %; starts before,
        // on, between and past the grade changes.
        let mut b = crate::road::RoadBuilder::new("rolling", 10.0);
        for (len, grade) in [
            (400.0, 0.0),
            (300.0, 0.003),
            (250.0, 0.015),
            (500.0, 0.0),
            (120.0, -0.005),
            (700.0, -0.02),
            (300.0, 0.01),
        ] {
            b = b.ramp(len, grade);
        }
        let road = b.build();
        for s0 in [-50.0, 0.0, 395.0, 700.0, 1460.0, 1600.0, 2500.0, 3000.0] {
            let mut along = ContextAlong::new(road.angles_from(s0));
            // Queries rise with some steps back, as the mix's Euler look-aheads do.
            let mut s = s0;
            for k in 0..400 {
                s += if k % 3 == 2 { -7.0 } else { 11.0 };
                let s = s.max(s0);
                let expected = context(road.angle_range(s0, s));
                assert_eq!(along.at(s), expected, "from {s0} m to {s} m");
            }
        }
    }

    #[test]
    fn the_believed_candidate_keeps_the_mix_unless_another_is_clearly_better() {
        let mut s = Scores::default();
        s.weight[0][0] = MIN_EVIDENCE;
        // The grey box (2) scored 1.3 times the learned map's (3) squared error.
        s.sse[0][0] = [4.0, 4.0, 1.3, 1.0, 5.0].map(|x| x * MIN_EVIDENCE);
        let (w, _) = s.mix(0, None, ALL);
        assert!(w[3] > w[2], "{w:?}");
        let (w, _) = s.mix(0, Some(2), ALL);
        assert!(w[2] > w[3], "{w:?}");
        // Twice as bad in squared error: the learned map leads again.
        s.sse[0][0][2] = 2.2 * MIN_EVIDENCE;
        let (w, _) = s.mix(0, Some(2), ALL);
        assert!(w[3] > w[2], "{w:?}");
        // Worse than constant speed, a believed candidate stays out.
        s.sse[0][0][2] = 4.1 * MIN_EVIDENCE;
        assert_eq!(s.mix(0, Some(2), ALL).0[2], 0.0);
    }

    #[test]
    fn constant_speed_fades_out_of_long_free_runs_when_a_model_has_a_share() {
        let mut mixes = [([0.5, 0.3, 0.0, 0.2, 0.0], 2.0); H];
        mixes[H - 1].1 = 3.0;
        let longest = SCORED_HORIZONS_S[H - 1];
        // At the longest scored horizon the scored mix holds.
        assert_eq!(EnsemblePredictor::mix_at(&mixes, longest).0, mixes[H - 1].0);
        // Halfway through the fade half of constant's share has moved, 3:2 to the models.
        let (w, sd) = EnsemblePredictor::mix_at(&mixes, longest + 0.5 * CONSTANT_FADE_S);
        let expect = [0.25, 0.3 + 0.15, 0.0, 0.2 + 0.1, 0.0];
        assert!(
            w.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12),
            "{w:?}"
        );
        assert_eq!(sd, 3.0);
        // After it, only the models.
        let (w, _) = EnsemblePredictor::mix_at(&mixes, longest + 2.0 * CONSTANT_FADE_S);
        assert!(
            w[0] == 0.0 && (w[1] - 0.6).abs() < 1e-12 && (w[3] - 0.4).abs() < 1e-12,
            "{w:?}"
        );
    }

    #[test]
    fn an_untrained_candidate_does_not_keep_constant_speeds_share_of_a_long_free_run() {
        // The CC predictor (1) untrained predicts constant speed and scored like it: its share
        // is constant speed's, so past the fade only the learned map (3) is left.
        let w = untrained_to_constant([0.3, 0.3, 0.0, 0.4, 0.0], [true, false, true, true, false]);
        assert!(
            (w[0] - 0.6).abs() < 1e-12 && w[1] == 0.0 && w[3] == 0.4,
            "{w:?}"
        );
        let far = SCORED_HORIZONS_S[H - 1] + 2.0 * CONSTANT_FADE_S;
        let faded = fade_out_constant(w, far);
        assert!(
            faded[0] == 0.0 && (faded[3] - 1.0).abs() < 1e-12,
            "{faded:?}"
        );
        // Without any trained model, constant speed keeps the whole mix.
        let w = untrained_to_constant(
            [0.5, 0.5, 0.0, 0.0, 0.0],
            [true, false, false, false, false],
        );
        assert_eq!(fade_out_constant(w, far), [1.0, 0.0, 0.0, 0.0, 0.0]);
    }
}
