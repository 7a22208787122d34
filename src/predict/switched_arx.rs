//! Switched ARX predictor for a cruise-controlled leader (section 5.2 of the thesis).
//!
//! 1. Set speed (5.2.1): mean and std of the speeds seen on "level" road, where the road angle is
//!    inside the conservative interval `alpha_down < alpha < alpha_up` of eq. (5.3)-(5.5) within
//!    which any road-legal truck holds its set speed.
//! 2. Thresholds (5.2.3): the road angles where the speed crosses `v_CC + k sigma_CC` upwards
//!    (downhill) or `v_CC - k sigma_CC` downwards (uphill), averaged.
//! 3. Two ARX(4,4,1) models on transformed data: downhill output `max(v - v_CC, 0)` from the
//!    angles beyond the downhill threshold (others zero), uphill output `min(v - v_CC, 0)` likewise.
//! 4. Prediction (5.2.4): `v_CC` plus both model outputs, saturated at the `v_DHSC` estimate (5.2.2,
//!    the largest smoothed speed seen).
//!
//! `SwitchedArxConfig::thesis()` is that method. The default improves on it where a gain was
//! measured on the long-haul scenario (`study blackbox`): the set speed is the mode of the
//! smoothed level-road speeds (the mean is biased by recoveries after hills), v_DHSC the plateau
//! the brake loop holds (the max is the onset overshoot plus noise), and the two ARX(4,4,1)
//! models (with an intercept) drive one speed-offset state, the uphill one while below v_CC and
//! the downhill one while above it, fitted on the (smoothed) samples of their regime with the
//! signed angle as input ([`Structure::SignedState`]); the thresholds follow from the fits.
//! Options kept for comparison: `InputTransform::Excess`, `dhsc_state`, `threshold_search`.
//!
//! Online: 1 s samples in a bounded store, refitted every `refit_every` samples; trajectories
//! integrate the predicted speed along the road map.

use super::arx::{arx_step, history, integrate};
use super::{ConstantSpeed, Estimates, Horizon, Observation, Predictor, RoadMap, Trajectory};
use crate::sysid::peaks::moving_average;
use crate::sysid::{Arx, ArxOrders, NormalEquations, UniformSamples};

/// Level-road angle bounds from eq. (5.3) with Tables 5.1 / 5.2 of the thesis [rad].
pub const ALPHA_DOWN: f64 = -0.0106;
pub const ALPHA_UP: f64 = 0.0047;

/// How the road angle is fed to the uphill / downhill models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputTransform {
    /// As in the thesis: the angle itself where it is beyond the threshold, zero elsewhere.
    Thesis,
    /// The angle minus the threshold where it is beyond it, zero elsewhere.
    Excess,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SwitchedArxConfig {
    pub orders: ArxOrders,
    /// Model sampling period [s].
    pub dt: f64,
    pub capacity: usize,
    pub refit_every: usize,
    pub alpha_down: f64,
    pub alpha_up: f64,
    /// Speed threshold multiple k of sigma_CC for detecting uphills/downhills.
    pub k_sigma: f64,
    /// Level-road samples needed for a set-speed estimate.
    pub min_level_samples: usize,
    /// Half width of the moving average used for crossings and the v_DHSC estimate [samples].
    pub smooth_half: usize,
    pub input: InputTransform,
    pub dhsc_state: bool,
    /// Set speed as the mode of the level-road speeds and sigma_CC from their median absolute
    /// deviation about it, instead of the plain mean/std: level road right after a hill (speed
    /// still recovering or coasting down from v_DHSC) biases the mean and inflates the std.
    pub robust_set_speed: bool,
    /// Choose the threshold angles by least free-run simulation error of the sub-models on the
    /// stored data (a grid over the angles outside the level interval) instead of averaging the
    /// angles at the speed crossings, which come late and so at steeper road (biased outwards).
    pub threshold_search: bool,
    /// Sub-model structure, see [`Structure`].
    pub structure: Structure,
}

/// How the uphill and downhill ARX models are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Structure {
    /// As in the thesis (5.2.3-5.2.4): two models on clipped data, outputs added to v_CC.
    Additive,
    /// One speed-offset state driven by the uphill model while below v_CC and by the downhill
    /// model while above it (an ARX(4,4,1) with an intercept each, fitted only on the samples
    /// where that regime is active, with the signed road angle as input), clamped at 0 and
    /// v_DHSC. This follows the physics: at full load (or coasting) the deviation rate is affine
    /// in the angle, also while recovering after the hill, and the controller saturates it at
    /// the set speed. The thresholds then follow from the intercepts.
    SignedState,
}

impl Default for SwitchedArxConfig {
    fn default() -> Self {
        SwitchedArxConfig {
            orders: ArxOrders::THESIS,
            dt: 1.0,
            capacity: 7200,
            refit_every: 60,
            alpha_down: ALPHA_DOWN,
            alpha_up: ALPHA_UP,
            k_sigma: 3.0,
            min_level_samples: 60,
            smooth_half: 3,
            input: InputTransform::Excess,
            dhsc_state: true,
            robust_set_speed: true,
            threshold_search: true,
            structure: Structure::SignedState,
        }
    }
}

impl SwitchedArxConfig {
    /// The method exactly as in section 5.2 of the thesis.
    pub fn thesis() -> Self {
        SwitchedArxConfig {
            input: InputTransform::Thesis,
            dhsc_state: false,
            robust_set_speed: false,
            threshold_search: false,
            structure: Structure::Additive,
            ..Default::default()
        }
    }
}

/// What the predictor has learned.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchedArxModel {
    pub v_cc: f64,
    pub sigma_cc: f64,
    pub v_dhsc: f64,
    /// Downhill / uphill threshold angles [rad] and how many crossings they average.
    pub alpha_d: Option<f64>,
    pub alpha_u: Option<f64>,
    pub n_down: usize,
    pub n_up: usize,
    pub down: Option<Arx>,
    pub up: Option<Arx>,
    /// Signed-state structure: regime models with their intercepts.
    pub signed: Option<SignedModels>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SignedModels {
    pub down: Arx,
    pub down_intercept: f64,
    pub up: Arx,
    pub up_intercept: f64,
}

#[derive(Debug, Clone)]
pub struct SwitchedArx {
    road: RoadMap,
    config: SwitchedArxConfig,
    store: UniformSamples,
    last: Option<Observation>,
    model: Option<SwitchedArxModel>,
    closed_at_fit: u64,
}

impl SwitchedArx {
    pub fn new(road: RoadMap) -> Self {
        Self::with_config(road, SwitchedArxConfig::default())
    }

    pub fn with_config(road: RoadMap, config: SwitchedArxConfig) -> Self {
        SwitchedArx {
            store: UniformSamples::new(config.dt, config.capacity),
            road,
            config,
            last: None,
            model: None,
            closed_at_fit: 0,
        }
    }

    pub fn model(&self) -> Option<&SwitchedArxModel> {
        self.model.as_ref()
    }

    /// Number of 1 s samples held (bounded by `capacity`).
    pub fn stored_samples(&self) -> usize {
        self.store.len()
    }

    fn down_input(&self, alpha: f64, alpha_d: f64) -> f64 {
        if alpha < alpha_d {
            match self.config.input {
                InputTransform::Thesis => alpha,
                InputTransform::Excess => alpha - alpha_d,
            }
        } else {
            0.0
        }
    }

    fn up_input(&self, alpha: f64, alpha_u: f64) -> f64 {
        if alpha > alpha_u {
            match self.config.input {
                InputTransform::Thesis => alpha,
                InputTransform::Excess => alpha - alpha_u,
            }
        } else {
            0.0
        }
    }

    fn refit(&mut self) {
        self.closed_at_fit = self.store.closed_total();
        let c = &self.config;
        let samples = self.store.samples();
        let alpha: Vec<f64> = samples.iter().map(|x| self.road.angle(x.s)).collect();
        let v: Vec<f64> = samples.iter().map(|x| x.v).collect();
        // 5.2.1: set speed from level-road samples.
        let mut level: Vec<f64> = v
            .iter()
            .zip(&alpha)
            .filter(|(_, &a)| a > c.alpha_down && a < c.alpha_up)
            .map(|(v, _)| *v)
            .collect();
        if level.len() < c.min_level_samples {
            return;
        }
        let (v_cc, sigma_cc) = if c.robust_set_speed {
            // The smoothed speed: less noise mixes the tail of deviations into the mode.
            let vs = moving_average(&v, c.smooth_half);
            level = vs
                .iter()
                .zip(&alpha)
                .filter(|(_, &a)| a > c.alpha_down && a < c.alpha_up)
                .map(|(v, _)| *v)
                .collect();
            let mode = smoothed_mode(&level, 0.01, 0.05);
            for x in level.iter_mut() {
                *x = (*x - mode).abs();
            }
            level.sort_by(f64::total_cmp);
            (mode, 1.4826 * level[level.len() / 2])
        } else {
            let n = level.len() as f64;
            let mean = level.iter().sum::<f64>() / n;
            let var = level.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (mean, var.sqrt())
        };
        // 5.2.3: threshold angles at the crossings of v_CC +/- k sigma, on a lightly smoothed speed
        // so that radar noise does not produce crossings; re-armed once back at v_CC.
        let vs = moving_average(&v, c.smooth_half);
        let (v1, v2) = (v_cc + c.k_sigma * sigma_cc, v_cc - c.k_sigma * sigma_cc);
        let (mut down_angles, mut up_angles) = (Vec::new(), Vec::new());
        let (mut armed_down, mut armed_up) = (false, false);
        for i in 1..vs.len() {
            if !samples[i].continuous {
                armed_down = false;
                armed_up = false;
            }
            if vs[i] <= v_cc {
                armed_down = true;
            }
            if vs[i] >= v_cc {
                armed_up = true;
            }
            if armed_down && vs[i - 1] <= v1 && vs[i] > v1 && alpha[i] < 0.0 {
                down_angles.push(alpha[i]);
                armed_down = false;
            }
            if armed_up && vs[i - 1] >= v2 && vs[i] < v2 && alpha[i] > 0.0 {
                up_angles.push(alpha[i]);
                armed_up = false;
            }
        }
        let mean = |x: &[f64]| (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64);
        // Keep what was learned before when the store no longer shows a crossing.
        let old = self.model.take();
        let alpha_d = mean(&down_angles).or(old.as_ref().and_then(|m| m.alpha_d));
        let alpha_u = mean(&up_angles).or(old.as_ref().and_then(|m| m.alpha_u));
        // 5.2.2: v_DHSC as the largest (smoothed) speed seen, or (robust) as the plateau the
        // brake loop holds: the mode of the upper half of the excursions when one is held for
        // long (the max is the onset overshoot plus noise).
        let v_max = vs.iter().copied().fold(v_cc, f64::max);
        let mut v_dhsc = v_max;
        if c.robust_set_speed && v_max > v_cc + c.k_sigma * sigma_cc {
            let top: Vec<f64> = vs
                .iter()
                .copied()
                .filter(|&x| x > v_cc + 0.5 * (v_max - v_cc))
                .collect();
            if top.len() >= 20 {
                let mode = smoothed_mode(&top, 0.01, 0.05);
                let held = top.iter().filter(|&&x| (x - mode).abs() < 0.1).count();
                if held >= 20 {
                    v_dhsc = mode;
                }
            }
        }
        let segs = self.store.segments();
        let fit = |target: &dyn Fn(f64) -> f64, input: &dyn Fn(f64) -> f64| -> Option<Arx> {
            let y: Vec<f64> = v.iter().map(|&x| target(x - v_cc)).collect();
            let u: Vec<f64> = alpha.iter().map(|&a| input(a)).collect();
            let data: Vec<(&[f64], &[f64])> = segs
                .iter()
                .map(|r| (&y[r.clone()], &u[r.clone()]))
                .collect();
            Arx::fit_segments(c.orders, &data)
                .ok()
                .filter(Arx::is_stable)
        };
        let signed = match c.structure {
            Structure::Additive => None,
            Structure::SignedState => {
                fit_signed(c.orders, &vs, &alpha, &segs, v_cc, sigma_cc, v_dhsc)
                    .filter(|_| !down_angles.is_empty() && !up_angles.is_empty())
                    .or_else(|| old.as_ref().and_then(|m| m.signed.clone()))
            }
        };
        let (mut alpha_d, mut alpha_u) = (alpha_d, alpha_u);
        if let Some(sm) = &signed {
            // The angle where each regime's deviation rate changes sign (at zero offset).
            // Leaving the set speed is gated by the level interval (no truck does it there).
            alpha_d = Some((-sm.down_intercept / sm.down.b.iter().sum::<f64>()).min(c.alpha_down));
            alpha_u = Some((-sm.up_intercept / sm.up.b.iter().sum::<f64>()).max(c.alpha_up));
        }
        let (down, up);
        if c.structure == Structure::SignedState {
            // The regime models carry the thresholds; the additive ones are not needed.
            down = None;
            up = None;
        } else if c.threshold_search {
            let sim_err = |m: &Arx,
                           target: &dyn Fn(f64) -> f64,
                           input: &dyn Fn(f64) -> f64,
                           lo: f64,
                           hi: f64| {
                let mut err = 0.0;
                for r in &segs {
                    let u: Vec<f64> = alpha[r.clone()].iter().map(|&a| input(a)).collect();
                    let y = simulate_clipped(m, &u, lo, hi);
                    err += y
                        .iter()
                        .zip(&v[r.clone()])
                        .map(|(p, &x)| (p - target(x - v_cc)).powi(2))
                        .sum::<f64>();
                }
                err
            };
            let span = v_dhsc - v_cc;
            let grid = |from: f64, to: f64| {
                let n = ((to - from).abs() / 0.001).round() as usize;
                (0..=n).map(move |k| from + (to - from) * k as f64 / n.max(1) as f64)
            };
            let mut best_down: Option<(f64, f64, Arx)> = None;
            if !down_angles.is_empty() {
                for ad in grid(c.alpha_down, -0.05) {
                    let input = |a: f64| self.down_input(a, ad);
                    if alpha.iter().filter(|&&a| a < ad).count() < 10 {
                        break;
                    }
                    if let Some(m) = fit(&|d| d.max(0.0), &input) {
                        let e = sim_err(&m, &|d| d.max(0.0), &input, 0.0, span);
                        if best_down.as_ref().is_none_or(|b| e < b.0) {
                            best_down = Some((e, ad, m));
                        }
                    }
                }
            }
            let mut best_up: Option<(f64, f64, Arx)> = None;
            if !up_angles.is_empty() {
                for au in grid(c.alpha_up, 0.06) {
                    let input = |a: f64| self.up_input(a, au);
                    if alpha.iter().filter(|&&a| a > au).count() < 10 {
                        break;
                    }
                    if let Some(m) = fit(&|d| d.min(0.0), &input) {
                        let e = sim_err(&m, &|d| d.min(0.0), &input, f64::NEG_INFINITY, 0.0);
                        if best_up.as_ref().is_none_or(|b| e < b.0) {
                            best_up = Some((e, au, m));
                        }
                    }
                }
            }
            down = best_down.map(|(_, ad, m)| {
                alpha_d = Some(ad);
                m
            });
            up = best_up.map(|(_, au, m)| {
                alpha_u = Some(au);
                m
            });
        } else {
            down = alpha_d.and_then(|ad| fit(&|d| d.max(0.0), &|a| self.down_input(a, ad)));
            up = alpha_u.and_then(|au| fit(&|d| d.min(0.0), &|a| self.up_input(a, au)));
        }
        // Keep a previously fitted sub-model when the new fit failed (e.g. became unstable).
        let keep = |new: Option<Arx>, old: Option<Arx>| new.or(old);
        self.model = Some(SwitchedArxModel {
            v_cc,
            sigma_cc,
            v_dhsc,
            alpha_d,
            alpha_u,
            n_down: down_angles.len(),
            n_up: up_angles.len(),
            down: keep(down, old.as_ref().and_then(|m| m.down.clone())),
            up: keep(up, old.as_ref().and_then(|m| m.up.clone())),
            signed,
        });
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Regime {
    Held,
    Down,
    Up,
}

impl SwitchedArx {
    fn predict_signed(
        &self,
        obs: &Observation,
        m: &SwitchedArxModel,
        sm: &SignedModels,
        horizon: &Horizon,
    ) -> Trajectory {
        let road = &self.road;
        let o = self.config.orders;
        let ny = o.output_lags().max(1);
        let nu = o.input_lags().max(1);
        let now_t = (obs.t / self.config.dt).round() * self.config.dt;
        let mut y: Vec<f64> = std::iter::once(obs.v)
            .chain(history(&self.store, ny, now_t, obs.v, |x| x.v))
            .take(ny)
            .map(|v| v - m.v_cc)
            .collect();
        let mut u: Vec<f64> = std::iter::once(obs.s)
            .chain(history(&self.store, nu, now_t, obs.s, |x| x.s))
            .take(nu)
            .map(|s| road.angle(s))
            .collect();
        let span = (m.v_dhsc - m.v_cc).max(0.0);
        // A start offset within the noise band counts as "held at the set speed".
        let band = 2.0 * m.sigma_cc;
        let mut regime = if y[0] > band {
            Regime::Down
        } else if y[0] < -band {
            Regime::Up
        } else {
            y.iter_mut().for_each(|x| *x = 0.0);
            Regime::Held
        };
        integrate(obs.t, obs.s, obs.v, self.config.dt, horizon, |s_prev, k| {
            if k > 1 {
                u.insert(0, road.angle(s_prev));
                u.truncate(nu);
            }
            let d = sm.down.step(&y, f64::NAN, &u) + sm.down_intercept;
            let w = sm.up.step(&y, f64::NAN, &u) + sm.up_intercept;
            let next = match regime {
                Regime::Down if d > 0.0 => d.min(span),
                Regime::Up if w < 0.0 => w,
                Regime::Down | Regime::Up => {
                    regime = Regime::Held;
                    0.0
                }
                // Leaving the set speed needs a road beyond the level interval (5.3)-(5.5).
                Regime::Held if d > 0.0 && u[0] < self.config.alpha_down => {
                    regime = Regime::Down;
                    d.min(span)
                }
                Regime::Held if w < 0.0 && u[0] > self.config.alpha_up => {
                    regime = Regime::Up;
                    w
                }
                Regime::Held => 0.0,
            };
            y.insert(0, next);
            y.truncate(ny);
            m.v_cc + next
        })
    }
}

/// Fits the two regime models of [`Structure::SignedState`]: rows where the smoothed offset is
/// clearly below (uphill regime) or above (downhill regime, excluding the v_DHSC plateau) zero.
#[allow(clippy::too_many_arguments)]
fn fit_signed(
    orders: ArxOrders,
    vs: &[f64],
    alpha: &[f64],
    segs: &[std::ops::Range<usize>],
    v_cc: f64,
    sigma_cc: f64,
    v_dhsc: f64,
) -> Option<SignedModels> {
    let n = orders.unknowns() + 1;
    let mut down = NormalEquations::new(n);
    let mut up = NormalEquations::new(n);
    let act = (2.0 * sigma_cc).max(0.05);
    let mut row = vec![0.0; n];
    for r in segs {
        for i in (r.start + orders.warmup())..r.end {
            let off = vs[i] - v_cc;
            let is_down = off > act && vs[i] < v_dhsc - act;
            let is_up = off < -act;
            if !(is_down || is_up) {
                continue;
            }
            // The smoothed speed: noise on the regressors would bias the AR part (errors in
            // variables) away from the integrator the physics has.
            for k in 0..orders.na {
                row[k] = -(vs[i - 1 - k] - v_cc);
            }
            for j in 0..orders.nb {
                row[orders.na + j] = alpha[i - orders.nk - j];
            }
            row[n - 1] = 1.0;
            let target = vs[i] - v_cc;
            if is_down {
                down.add(&row, target);
            } else {
                up.add(&row, target);
            }
        }
    }
    let solve = |ne: &NormalEquations| -> Option<(Arx, f64)> {
        if ne.rows() < 3 * n {
            return None;
        }
        let th = ne.solve().ok()?;
        let m = Arx {
            orders,
            a: th.iter().take(orders.na).copied().collect(),
            b: th.iter().skip(orders.na).take(orders.nb).copied().collect(),
        };
        m.is_stable().then_some((m, th[n - 1]))
    };
    let (down, down_intercept) = solve(&down)?;
    let (up, up_intercept) = solve(&up)?;
    Some(SignedModels {
        down,
        down_intercept,
        up,
        up_intercept,
    })
}

/// Free-run simulation of a sub-model from rest with its output clipped to [lo, hi] and fed back.
fn simulate_clipped(m: &Arx, u: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let o = m.orders;
    let (ny, nu) = (o.output_lags().max(1), o.input_lags().max(1));
    let mut y_hist = vec![0.0; ny];
    let mut u_hist = vec![0.0; nu];
    let mut out = Vec::with_capacity(u.len());
    for (n, &un) in u.iter().enumerate() {
        let y = if n == 0 {
            0.0
        } else {
            arx_step(m, &mut y_hist, &u_hist).clamp(lo, hi)
        };
        if n > 0 {
            y_hist[0] = y;
        }
        out.push(y);
        u_hist.insert(0, un);
        u_hist.truncate(nu);
    }
    out
}

/// Mode of a sample: histogram with bins of `bin` [m/s] smoothed by a Gaussian kernel of std
/// `bandwidth`, argmax refined to the bin centre.
pub fn smoothed_mode(x: &[f64], bin: f64, bandwidth: f64) -> f64 {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    // Also catches NaN bounds.
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return lo;
    }
    let n = ((hi - lo) / bin).ceil() as usize + 1;
    let mut counts = vec![0.0; n];
    for &v in x {
        counts[((v - lo) / bin) as usize] += 1.0;
    }
    let half = (3.0 * bandwidth / bin).ceil() as isize;
    let kernel: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 * bin / bandwidth).powi(2)).exp())
        .collect();
    let mut best = (f64::NEG_INFINITY, 0usize);
    for i in 0..n {
        let mut d = 0.0;
        for (j, w) in kernel.iter().enumerate() {
            let k = i as isize + j as isize - half;
            if k >= 0 && (k as usize) < n {
                d += w * counts[k as usize];
            }
        }
        if d > best.0 {
            best = (d, i);
        }
    }
    lo + (best.1 as f64 + 0.5) * bin
}

impl Predictor for SwitchedArx {
    fn name(&self) -> &'static str {
        "switched_arx"
    }

    fn observe(&mut self, obs: &Observation) {
        if !(obs.t.is_finite() && obs.s.is_finite() && obs.v.is_finite()) {
            return;
        }
        self.last = Some(*obs);
        self.store.push(obs.t, obs.s, obs.v);
        let new = self.store.closed_total() - self.closed_at_fit;
        // Refit more often until trained, so that the constant-speed fallback ends early.
        let every = if self.is_trained() {
            self.config.refit_every
        } else {
            self.config.refit_every.min(10)
        };
        if new >= every as u64 {
            self.refit();
        }
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some(obs) = self.last else {
            return Trajectory::default();
        };
        let Some(m) = self.model.as_ref().filter(|_| self.is_trained()) else {
            return ConstantSpeed::from_observation(&obs, horizon);
        };
        if let Some(sm) = &m.signed {
            return self.predict_signed(&obs, m, sm, horizon);
        }
        let (Some(down), Some(up), Some(ad), Some(au)) = (&m.down, &m.up, m.alpha_d, m.alpha_u)
        else {
            return ConstantSpeed::from_observation(&obs, horizon);
        };
        let road = &self.road;
        let o = self.config.orders;
        let ny = o.output_lags().max(1);
        let nu = o.input_lags().max(1);
        let now_t = (obs.t / self.config.dt).round() * self.config.dt;
        let past_v = history(&self.store, ny, now_t, obs.v, |x| x.v);
        let past_s = history(&self.store, nu, now_t, obs.s, |x| x.s);
        let offsets = |f: fn(f64) -> f64| -> Vec<f64> {
            std::iter::once(obs.v)
                .chain(past_v.iter().copied())
                .take(ny)
                .map(|v| f(v - m.v_cc))
                .collect()
        };
        let mut yd = offsets(|d| d.max(0.0));
        let mut yu = offsets(|d| d.min(0.0));
        let angles: Vec<f64> = std::iter::once(obs.s)
            .chain(past_s.iter().copied())
            .take(nu)
            .map(|s| road.angle(s))
            .collect();
        let mut ud: Vec<f64> = angles.iter().map(|&a| self.down_input(a, ad)).collect();
        let mut uu: Vec<f64> = angles.iter().map(|&a| self.up_input(a, au)).collect();
        let v_max = m.v_dhsc.max(m.v_cc);
        integrate(obs.t, obs.s, obs.v, self.config.dt, horizon, |s_prev, k| {
            if k > 1 {
                let a = road.angle(s_prev);
                ud.insert(0, self.down_input(a, ad));
                ud.truncate(nu);
                uu.insert(0, self.up_input(a, au));
                uu.truncate(nu);
            }
            // The downhill model only raises, the uphill model only lowers the speed.
            let d = arx_step(down, &mut yd, &ud).max(0.0);
            let u = arx_step(up, &mut yu, &uu).min(0.0);
            yd[0] = d;
            yu[0] = u;
            let mut v = m.v_cc + d + u;
            if v > v_max {
                v = v_max;
                if self.config.dhsc_state {
                    yd[0] = (v_max - m.v_cc - u).max(0.0);
                }
            }
            v
        })
    }

    fn is_trained(&self) -> bool {
        self.model
            .as_ref()
            .is_some_and(|m| match self.config.structure {
                Structure::Additive => m.down.is_some() && m.up.is_some(),
                Structure::SignedState => m.signed.is_some(),
            })
    }

    fn estimates(&self) -> Estimates {
        Estimates {
            v_cc: self.model.as_ref().map(|m| m.v_cc),
            v_dhsc: self.model.as_ref().map(|m| m.v_dhsc),
            controller: None,
        }
    }

    fn sample_period_s(&self) -> Option<f64> {
        Some(self.config.dt)
    }

    fn reset(&mut self) {
        self.store.clear();
        self.last = None;
        self.model = None;
        self.closed_at_fit = 0;
    }
}
