//! Switched grey-box predictor for look-ahead cruise controlled leaders (thesis section 5.3).
//!
//! What is learned online from the observed speed (all memory bounded):
//! - v_CC as the kernel mode of a histogram of level-road speeds (5.3.1; the mode of all speeds
//!   until there are enough) and v_DHSC from the top 10 % of the histogram of all speeds
//!   (a local maximum there, else the highest observed speed, 5.3.6);
//! - the radar noise level (from second differences), which sets the band around v_CC outside
//!   which the speed counts as a prominent peak or dip (5.3.3);
//! - the integrated affine model (5.9) `v(t) = v0 + c1 * int(alpha) + c0 * t` of coasting, fitted
//!   between each LACC dip and the following peak (or the start of DHSC braking), and of the
//!   uphill full-load drive around each uphill dip (5.3.5). The drive model gets an extra
//!   constant-power term `cp * int(1/v)`, which the data decides on (it is dropped unless the
//!   observed uphills span enough speed): trucks that downshift hold power, not torque, on long
//!   climbs, and the pure affine model would let the speed fall forever there;
//! - how the leader starts its profiles before downhills (the "start rule"): the thesis' symmetric
//!   profile (5.3.4), a peak target below v_DHSC (coasting starts at the last moment that avoids
//!   braking), the affine start-time model (5.10), or no look-ahead at all (a CC leader): the
//!   rule that best explains the observed dip depths is used ([`start_rule`]).
//!
//! Prediction simulates the switched model along the road map in distance steps: on level road
//! the speed returns to v_CC as fast as full load or coasting allow; uphills and downhills follow
//! from the fitted accelerations (the uphill/downhill angle thresholds of 5.3.5 are where those
//! accelerations change sign); DHSC is a state that holds v_DHSC until the downhill ends (5.3.6);
//! before each downhill the start rule places the coasting start. Times come from integrating the
//! predicted speed, so the trajectory never uses the true future. A leader seen coasting now
//! (its recent acceleration matches the coast model, not the full-load recovery) is predicted to
//! keep coasting until the downhill ahead has lifted it above v_CC.
//!
//! Self-validation ([`self_check`]): every 10 s the predictor stores its own 150 s prediction and
//! later scores it against the measured speed, next to constant speed (forgotten over 300 s).
//! Once there is evidence and the model is worse than constant speed, it is not trusted and
//! predicts constant speed (`is_trained` false): the MPC never gets a model that loses to the
//! baseline on recent data, e.g. early in training on a hilly road.
//!
//! Files: [`estimation`] (set speeds, noise, segments, mode models), [`start_rule`],
//! [`simulation`] (the prediction), [`self_check`].

mod estimation;
pub(crate) mod self_check;
mod simulation;
pub mod start_rule;

use std::collections::VecDeque;

use super::{ConstantSpeed, Estimates, Horizon, Observation, Predictor, RoadMap, Trajectory};
use crate::control::ControllerKind;
use crate::sysid::stats::{self, Histogram};
pub use estimation::ModeModel;
use estimation::SegmentFit;
use self_check::SelfCheck;
pub use self_check::Validation;
use start_rule::DownhillEvent;
pub use start_rule::StartRule;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreyboxConfig {
    /// Observations kept for segmentation [samples]; profiles longer than this are not learned.
    pub history_len: usize,
    /// At most this many learned segments of each kind are kept (oldest dropped).
    pub max_segments: usize,
    /// Refit period [s].
    pub refit_period_s: f64,
    /// Distance step of the prediction [m].
    pub ds_m: f64,
    /// Observed time needed before the predictor trusts its estimates [s].
    pub min_observed_s: f64,
}

impl Default for GreyboxConfig {
    fn default() -> Self {
        GreyboxConfig {
            history_len: 1800,
            max_segments: 64,
            refit_period_s: 10.0,
            ds_m: 10.0,
            min_observed_s: 120.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    s: f64,
    v: f64,
    /// Mean road angle travelled since the previous sample [rad].
    alpha: f64,
}

/// The estimates everything else is derived from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreyboxModel {
    pub v_cc: f64,
    pub v_dhsc: f64,
    /// Speed band around v_CC that counts as cruising [m/s].
    pub band: f64,
    pub coast: Option<ModeModel>,
    pub drive: Option<ModeModel>,
    pub rule: StartRule,
    /// Deepest coasting dip observed below v_CC: the leader's floor while coasting [m/s].
    pub max_dip: f64,
    /// Longest observed time from coasting start to the dip [s].
    pub max_lead_s: f64,
}

pub struct SwitchedGreybox {
    road: RoadMap,
    config: GreyboxConfig,
    /// Mean road angle of each `ds_m` cell from the road start (a cache of the map).
    cell_angle: Vec<f64>,
    history: VecDeque<Sample>,
    /// Level-road speeds (for v_CC).
    histogram: Histogram,
    /// All speeds (for v_DHSC).
    speed_histogram: Histogram,
    coast_segments: VecDeque<SegmentFit>,
    drive_segments: VecDeque<SegmentFit>,
    events: VecDeque<DownhillEvent>,
    /// Samples before this time have been segmented for good.
    committed_until: f64,
    next_refit_t: f64,
    first_t: Option<f64>,
    model: Option<GreyboxModel>,
    noise_std: f64,
    /// Evidence for look-ahead: profiles with a coasting dip vs downhills taken without one.
    lacc_votes: (usize, usize),
    /// Own predictions waiting for the leader to reach them, and their scores against constant
    /// speed's.
    self_check: SelfCheck,
}

/// Bin width of the speed histograms [m/s]: well below the radar noise (0.125 m/s, section
/// 5.1), so the kernel smoothing, not the binning, sets the resolution of the mode.
const HIST_BIN: f64 = 0.05;
/// Highest speed the histograms count [m/s] (216 km/h, above any truck).
const HIST_MAX: f64 = 60.0;
/// Radar noise assumed until the history is long enough to estimate it [m/s] (the thesis'
/// radar: 0.125 m/s).
const INITIAL_NOISE_STD: f64 = 0.1;

impl SwitchedGreybox {
    pub fn new(road: RoadMap) -> Self {
        Self::with_config(road, GreyboxConfig::default())
    }

    pub fn with_config(road: RoadMap, config: GreyboxConfig) -> Self {
        let ds = config.ds_m;
        let n = (road.length() / ds).ceil() as usize + 1;
        let start = road.start();
        let cell_angle = (0..n)
            .map(|k| {
                let a = start + k as f64 * ds;
                road.mean_grade(a, a + ds).atan()
            })
            .collect();
        SwitchedGreybox {
            road,
            config,
            cell_angle,
            history: VecDeque::with_capacity(config.history_len),
            histogram: Histogram::new(0.0, HIST_BIN, (HIST_MAX / HIST_BIN) as usize),
            speed_histogram: Histogram::new(0.0, HIST_BIN, (HIST_MAX / HIST_BIN) as usize),
            coast_segments: VecDeque::new(),
            drive_segments: VecDeque::new(),
            events: VecDeque::new(),
            committed_until: f64::NEG_INFINITY,
            next_refit_t: f64::NEG_INFINITY,
            first_t: None,
            model: None,
            noise_std: INITIAL_NOISE_STD,
            lacc_votes: (0, 0),
            self_check: SelfCheck::default(),
        }
    }

    /// The current estimates (None until v_CC is known).
    pub fn model(&self) -> Option<&GreyboxModel> {
        self.model.as_ref()
    }

    /// Downhill profiles seen with and without a coasting dip before them.
    pub fn lookahead_evidence(&self) -> (usize, usize) {
        self.lacc_votes
    }

    /// Estimated radar speed noise [m/s].
    pub fn noise_std(&self) -> f64 {
        self.noise_std
    }

    /// The cell holding `s`; cells continue past the road's end (clamping here put a leader past
    /// the end into the last cell: its predicted positions stopped advancing a horizon's length
    /// past the end, and the MPC behind it braked for a leader it believed stopped).
    #[inline]
    fn cell(&self, s: f64) -> usize {
        ((s - self.road.start()) / self.config.ds_m).max(0.0) as usize
    }

    /// Road angle of cell `k`; past the end the last grade continues, as in [`crate::road::Road::grade`].
    #[inline]
    fn cell_angle(&self, k: usize) -> f64 {
        self.cell_angle[k.min(self.cell_angle.len() - 1)]
    }

    fn path_angle(&self, a: f64, b: f64) -> f64 {
        if (b - a).abs() < 1e-6 {
            self.road.angle(a)
        } else {
            self.road.mean_grade(a, b).atan()
        }
    }

    /// Start of cell `a` and end of cell `b` [m].
    fn cell_span(&self, a: usize, b: usize) -> (f64, f64) {
        let ds = self.config.ds_m;
        let start = self.road.start();
        (start + a as f64 * ds, start + (b + 1) as f64 * ds)
    }
}

/// Appends `x`, dropping the oldest element first when `q` already holds `cap`.
pub(crate) fn push_capped<T>(q: &mut VecDeque<T>, x: T, cap: usize) {
    if q.len() >= cap {
        q.pop_front();
    }
    q.push_back(x);
}

impl Predictor for SwitchedGreybox {
    fn name(&self) -> &'static str {
        "switched_greybox"
    }

    fn observe(&mut self, obs: &Observation) {
        if !obs.is_finite() {
            return;
        }
        if let Some(last) = self.history.back() {
            if obs.t <= last.t {
                return;
            }
        }
        let alpha = match self.history.back() {
            Some(p) => self.path_angle(p.s, obs.s),
            None => self.road.angle(obs.s),
        };
        push_capped(
            &mut self.history,
            Sample {
                t: obs.t,
                s: obs.s,
                v: obs.v,
                alpha,
            },
            self.config.history_len,
        );
        self.speed_histogram.add(obs.v);
        // The set-speed histogram counts level-road speeds only: a long climb at full power
        // gives a long plateau at the crawl speed, a long descent one at v_DHSC. No steadiness
        // filter: an LACC rarely holds v_CC for long on a hilly road, and the slow drifts that
        // pass a steadiness test (coasting on gentle slopes) sit below v_CC.
        if stats::is_level(alpha) {
            self.histogram.add(obs.v);
        }
        self.first_t.get_or_insert(obs.t);
        if obs.t >= self.next_refit_t {
            self.refit();
            self.next_refit_t = obs.t + self.config.refit_period_s;
        }
        self.self_check.score(obs);
        self.issue_check(obs);
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some((t0, s0, v0)) = self.current_speed() else {
            return Trajectory::default();
        };
        let model = if self.is_trained() {
            self.model_prediction(horizon)
        } else {
            None
        };
        model.unwrap_or_else(|| {
            ConstantSpeed::from_observation(
                &Observation {
                    t: t0,
                    s: s0,
                    v: v0,
                },
                horizon,
            )
        })
    }

    fn is_trained(&self) -> bool {
        let observed = match (self.first_t, self.history.back()) {
            (Some(a), Some(b)) => b.t - a >= self.config.min_observed_s,
            _ => false,
        };
        observed
            && self.model.is_some_and(|m| m.coast.is_some())
            && self.self_check.validation().trusts_model()
    }

    fn estimates(&self) -> Estimates {
        let controller = self.model.map(|m| {
            if m.rule == StartRule::None {
                ControllerKind::Cc
            } else {
                ControllerKind::Lacc
            }
        });
        Estimates {
            v_cc: self.model.map(|m| m.v_cc),
            v_dhsc: self.model.map(|m| m.v_dhsc),
            controller: if self.events.is_empty() {
                None
            } else {
                controller
            },
        }
    }

    /// Its windows and history are counted in samples of about 1 s.
    fn sample_period_s(&self) -> Option<f64> {
        Some(1.0)
    }

    fn reset(&mut self) {
        *self = Self::with_config(self.road.clone(), self.config);
    }
}
