//! `leadpredict evaluate`: runs a predictor over a leader log and scores it.
//!
//! LOG.csv: header with `t_s,position_m,speed_mps` (leader position along the road profile and its
//! measured speed), optional `true_speed_mps` and `controller` (`cc`/`lacc`). `#` lines are comments.
//!
//! - Thesis mode: the predictor observes t < T only, then predicts the whole test period from that
//!   state in one run; the prediction is compared with the log at the logged positions (speed as a
//!   function of position, so timing drift does not count), RMSE (4.6) and NRMSE (4.7).
//! - Horizon mode: the predictor keeps observing the test samples online; at every test second a
//!   fresh prediction (150 s by default) from the current measurement along its own integrated
//!   positions is compared with the log at the same times. Constant speed is scored on the same
//!   samples.
//! - For predictors that name the leader's controller: the fraction of test time they are right.
//!
//! The reference is `true_speed_mps` when the log has it (like the thesis' noise-free reference),
//! otherwise the measured speed; both are reported in thesis mode.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{anyhow, bail, Context};
use serde::Serialize;

use crate::control::ControllerKind;
use crate::predict::{self, interp, Horizon, Observation, Predictor};
use crate::road::Road;
use crate::sysid::{nrmse, rmse};

/// Slack on positions outside the road profile [m]: position estimates are noisy near the ends.
pub const POSITION_SLACK_M: f64 = 5.0;

/// A leader log in the `evaluate` format.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LeaderLog {
    pub t: Vec<f64>,
    pub s: Vec<f64>,
    pub v: Vec<f64>,
    pub true_v: Option<Vec<f64>>,
    pub controller: Option<Vec<ControllerKind>>,
}

impl LeaderLog {
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The reference speed: true speed when logged, else the measured one.
    pub fn reference(&self) -> &[f64] {
        self.true_v.as_deref().unwrap_or(&self.v)
    }

    pub fn load(path: &Path) -> anyhow::Result<LeaderLog> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read leader log", path.display()))?;
        Self::parse(&text, path)
    }

    /// Parses log text; `file` names the log in errors, which also give the 1-based line.
    pub fn parse(text: &str, file: &Path) -> anyhow::Result<LeaderLog> {
        let f = file.display();
        let mut log = LeaderLog::default();
        let mut cols: Option<Cols> = None;
        let mut true_v = Vec::new();
        let mut controller = Vec::new();
        for (idx, raw) in text.lines().enumerate() {
            let line = idx + 1;
            let row = raw.trim();
            if row.is_empty() || row.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = row.split(',').map(str::trim).collect();
            let Some(c) = &cols else {
                let find = |name: &str| fields.iter().position(|x| *x == name);
                let need = |name: &str| {
                    find(name).ok_or_else(|| {
                        anyhow!("{f}:{line}: header lacks column `{name}` (found: {row})")
                    })
                };
                cols = Some(Cols {
                    t: need("t_s")?,
                    s: need("position_m")?,
                    v: need("speed_mps")?,
                    true_v: find("true_speed_mps"),
                    controller: find("controller"),
                    n: fields.len(),
                });
                continue;
            };
            if fields.len() != c.n {
                bail!(
                    "{f}:{line}: expected {} fields, found {}",
                    c.n,
                    fields.len()
                );
            }
            let num = |i: usize, name: &str| -> anyhow::Result<f64> {
                let x: f64 = fields[i]
                    .parse()
                    .map_err(|_| anyhow!("{f}:{line}: {name} `{}` is not a number", fields[i]))?;
                if !x.is_finite() {
                    bail!("{f}:{line}: {name} is {x}");
                }
                Ok(x)
            };
            let t = num(c.t, "t_s")?;
            if let Some(&prev) = log.t.last() {
                if t <= prev {
                    bail!("{f}:{line}: t_s = {t} is not after the previous time {prev} (time must increase)");
                }
            }
            log.t.push(t);
            log.s.push(num(c.s, "position_m")?);
            let v = num(c.v, "speed_mps")?;
            log.v.push(v);
            if let Some(i) = c.true_v {
                true_v.push(num(i, "true_speed_mps")?);
            }
            if let Some(i) = c.controller {
                controller.push(match fields[i].to_ascii_lowercase().as_str() {
                    "cc" => ControllerKind::Cc,
                    "lacc" => ControllerKind::Lacc,
                    other => bail!("{f}:{line}: controller `{other}` is neither `cc` nor `lacc`"),
                });
            }
        }
        if cols.is_none() {
            bail!("{f}:1: no header line with `t_s,position_m,speed_mps`");
        }
        if log.t.len() < 2 {
            bail!("{f}: needs at least two data rows");
        }
        if !true_v.is_empty() {
            log.true_v = Some(true_v);
        }
        if !controller.is_empty() {
            log.controller = Some(controller);
        }
        Ok(log)
    }

    /// Checks that every position lies on the road; the error names the data line (1-based,
    /// counting from the first data row after a one-line header, as written by [`Self::write_csv`]
    /// and by `simulate`), so call it with `line_of` from the parse when available.
    pub fn check_on_road(&self, road: &Road, file: &Path) -> anyhow::Result<()> {
        self.check_on_road_lines(road, file, |i| i + 2)
    }

    fn check_on_road_lines(
        &self,
        road: &Road,
        file: &Path,
        line_of: impl Fn(usize) -> usize,
    ) -> anyhow::Result<()> {
        let (a, b) = (
            road.start() - POSITION_SLACK_M,
            road.end() + POSITION_SLACK_M,
        );
        if let Some(i) = self.s.iter().position(|&s| s < a || s > b) {
            bail!(
                "{}:{}: position_m = {} is outside the road `{}` [{}, {}] m",
                file.display(),
                line_of(i),
                self.s[i],
                road.name(),
                road.start(),
                road.end()
            );
        }
        Ok(())
    }

    pub fn write_csv(&self, path: &Path) -> anyhow::Result<()> {
        let mut out = String::from("t_s,position_m,speed_mps");
        if self.true_v.is_some() {
            out.push_str(",true_speed_mps");
        }
        if self.controller.is_some() {
            out.push_str(",controller");
        }
        out.push('\n');
        for i in 0..self.len() {
            out.push_str(&format!("{},{},{}", self.t[i], self.s[i], self.v[i]));
            if let Some(tv) = &self.true_v {
                out.push_str(&format!(",{}", tv[i]));
            }
            if let Some(c) = &self.controller {
                out.push_str(&format!(",{}", c[i]));
            }
            out.push('\n');
        }
        std::fs::write(path, out).with_context(|| format!("{}: cannot write", path.display()))
    }
}

struct Cols {
    t: usize,
    s: usize,
    v: usize,
    true_v: Option<usize>,
    controller: Option<usize>,
    n: usize,
}

/// Line numbers of the data rows of a log text (1-based), for error messages after parsing.
pub fn data_lines(text: &str) -> Vec<usize> {
    let mut header = false;
    let mut out = Vec::new();
    for (idx, raw) in text.lines().enumerate() {
        let row = raw.trim();
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        if !header {
            header = true;
            continue;
        }
        out.push(idx + 1);
    }
    out
}

#[derive(Debug, Clone, clap::Args)]
pub struct EvaluateArgs {
    /// Leader log CSV (t_s,position_m,speed_mps[,true_speed_mps][,controller]).
    #[arg(long)]
    pub log: PathBuf,
    /// Road profile CSV the positions refer to.
    #[arg(long)]
    pub road: PathBuf,
    /// Predictor name (constant, arx, switched_arx, switched_greybox, auto).
    #[arg(long)]
    pub predictor: String,
    /// Train on samples before this time [s].
    #[arg(long, default_value_t = 1200.0)]
    pub train_until: f64,
    /// Output directory for evaluation.json and the plot.
    #[arg(long)]
    pub out: PathBuf,
    /// Prediction horizon of horizon mode [s].
    #[arg(long, default_value_t = 150.0)]
    pub horizon: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ThesisMode {
    /// RMSE / NRMSE against the reference speed.
    pub rmse: f64,
    pub nrmse: f64,
    /// Against the measured (noisy) speed.
    pub rmse_vs_measured: f64,
    pub nrmse_vs_measured: f64,
    /// Constant speed (the last training measurement) on the same samples.
    pub constant_rmse: f64,
    pub constant_nrmse: f64,
    /// Whether the predictor was trained at the split (otherwise it predicted constant speed).
    pub trained_at_split: bool,
    pub v_cc: Option<f64>,
    pub v_dhsc: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct StepError {
    pub step_s: f64,
    pub rmse: f64,
    pub constant_rmse: f64,
    pub samples: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct HorizonMode {
    pub horizon_s: f64,
    pub predictions: usize,
    /// Fraction of the predictions made while the predictor was trained.
    pub trained_fraction: f64,
    pub steps: Vec<StepError>,
    /// Over every step 1..horizon of every prediction.
    pub rmse: f64,
    pub nrmse: f64,
    pub constant_rmse: f64,
    pub constant_nrmse: f64,
    /// Over the steps 60..150 s.
    pub rmse_60_150: f64,
    pub constant_rmse_60_150: f64,
    /// 1 - rmse_60_150 / constant_rmse_60_150.
    pub gain_60_150: f64,
    /// Coverage of the predicted uncertainty band, for predictors that give one.
    pub band: Option<BandCoverage>,
    /// RMSE at every prediction step 1, 2, .. horizon s [m/s] (NaN where no sample reached
    /// that far), the predictor's and constant speed's: the horizon figure.
    pub rmse_by_step: Vec<f64>,
    pub constant_rmse_by_step: Vec<f64>,
}

/// How often the reference lies within the predicted standard deviation of a horizon-mode
/// prediction (steps 1..horizon; a calibrated Gaussian band holds 68 % and 95 %).
#[derive(Debug, Clone, Serialize)]
pub struct BandCoverage {
    pub within_1_std: f64,
    pub within_2_std: f64,
    /// Mean predicted std over the same points [m/s].
    pub mean_std: f64,
    pub points: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Classifier {
    /// Fraction of test time the predictor named the logged controller.
    pub fraction_correct: f64,
    pub test_time_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EvaluationReport {
    pub predictor: String,
    pub log: String,
    pub road: String,
    pub train_until_s: f64,
    pub train_samples: usize,
    pub test_samples: usize,
    /// Which log column the errors are measured against.
    pub reference: &'static str,
    pub thesis_mode: ThesisMode,
    pub horizon_mode: HorizonMode,
    pub classifier: Option<Classifier>,
    pub plot: Option<String>,
    /// Thesis-mode series for plots: test times, reference, prediction at the logged positions.
    #[serde(skip)]
    pub series: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

impl std::fmt::Display for EvaluationReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let tm = &self.thesis_mode;
        let hm = &self.horizon_mode;
        writeln!(
            f,
            "predictor {} on {} (road {}), train t < {} s: {} train / {} test samples, reference {}",
            self.predictor,
            self.log,
            self.road,
            self.train_until_s,
            self.train_samples,
            self.test_samples,
            self.reference
        )?;
        writeln!(
            f,
            "thesis mode: RMSE {:.3} m/s, NRMSE {:.3} (vs measured: {:.3} m/s, {:.3}); constant: RMSE {:.3} m/s, NRMSE {:.3}{}",
            tm.rmse,
            tm.nrmse,
            tm.rmse_vs_measured,
            tm.nrmse_vs_measured,
            tm.constant_rmse,
            tm.constant_nrmse,
            if tm.trained_at_split { "" } else { "  [NOT TRAINED at the split: constant-speed fallback]" }
        )?;
        if let (Some(a), Some(b)) = (tm.v_cc, tm.v_dhsc) {
            writeln!(
                f,
                "  estimates at split: v_CC {:.2} km/h, v_DHSC {:.2} km/h",
                a * 3.6,
                b * 3.6
            )?;
        }
        writeln!(
            f,
            "horizon mode ({} predictions of {} s, trained {:.0} %):",
            hm.predictions,
            hm.horizon_s,
            100.0 * hm.trained_fraction
        )?;
        writeln!(f, "  step [s]   RMSE [m/s]   constant [m/s]")?;
        for s in &hm.steps {
            writeln!(
                f,
                "  {:>8.0}   {:>10.3}   {:>14.3}",
                s.step_s, s.rmse, s.constant_rmse
            )?;
        }
        writeln!(
            f,
            "  overall RMSE {:.3} m/s NRMSE {:.3}; constant RMSE {:.3} m/s NRMSE {:.3}",
            hm.rmse, hm.nrmse, hm.constant_rmse, hm.constant_nrmse
        )?;
        writeln!(
            f,
            "  60-150 s: RMSE {:.3} m/s vs constant {:.3} m/s ({:+.0} %)",
            hm.rmse_60_150,
            hm.constant_rmse_60_150,
            -100.0 * hm.gain_60_150
        )?;
        if let Some(b) = &hm.band {
            writeln!(
                f,
                "  uncertainty band: {:.1} % within 1 std, {:.1} % within 2 std (mean std {:.3} m/s)",
                100.0 * b.within_1_std,
                100.0 * b.within_2_std,
                b.mean_std
            )?;
        }
        if let Some(c) = &self.classifier {
            writeln!(
                f,
                "classifier: right controller {:.1} % of {:.0} s test time",
                100.0 * c.fraction_correct,
                c.test_time_s
            )?;
        }
        if let Some(p) = &self.plot {
            writeln!(f, "plot: {p}")?;
        }
        Ok(())
    }
}

/// Steps reported individually in horizon mode [s].
pub const REPORTED_STEPS: [f64; 6] = [5.0, 10.0, 30.0, 60.0, 100.0, 150.0];

/// Scores `predictor` on `log`; see the module documentation.
pub fn evaluate_log(
    log: &LeaderLog,
    predictor: &mut dyn Predictor,
    train_until: f64,
    horizon_s: f64,
) -> anyhow::Result<EvaluationReport> {
    let n_train = log.t.partition_point(|&t| t < train_until);
    if n_train == 0 {
        bail!(
            "no log sample before --train-until {train_until} s (log starts at {} s)",
            log.t[0]
        );
    }
    if n_train >= log.len() {
        bail!(
            "no log sample at or after --train-until {train_until} s (log ends at {} s)",
            log.t[log.len() - 1]
        );
    }
    if horizon_s.is_nan() || horizon_s <= 0.0 {
        bail!("horizon must be positive, got {horizon_s} s");
    }
    // A predictor whose model steps at a fixed period counts samples: a sparser log would be read
    // as if time ran slower (SampledEvery only thins denser feeds).
    if let Some(period) = predictor.sample_period_s() {
        let mut spacing: Vec<f64> = log.t.windows(2).map(|w| w[1] - w[0]).collect();
        spacing.sort_by(f64::total_cmp);
        let median = spacing.get(spacing.len() / 2).copied().unwrap_or(0.0);
        if median > 1.5 * period {
            bail!(
                "the log's samples are {median} s apart (median), but predictor {} models steps \
                 of {period} s: it needs a log at least that dense (scenario [sim] leader_log_dt_s)",
                predictor.name()
            );
        }
    }
    let obs = |i: usize| Observation {
        t: log.t[i],
        s: log.s[i],
        v: log.v[i],
    };
    let reference = log.reference();
    predictor.reset();
    for i in 0..n_train {
        predictor.observe(&obs(i));
    }

    // Thesis mode: one prediction over the whole test period, compared by position.
    let t_end = log.t[log.len() - 1];
    let last_train = n_train - 1;
    let span = 2.0 * (t_end - log.t[last_train]) + 300.0;
    let long = predictor.predict(&Horizon {
        length_s: span,
        dt: 1.0,
    });
    if long.is_empty() {
        bail!(
            "predictor {} returned an empty trajectory",
            predictor.name()
        );
    }
    let at_positions: Vec<f64> = (n_train..log.len())
        .map(|i| interp(&long.s, &long.v, log.s[i]))
        .collect();
    let test_ref = &reference[n_train..];
    let test_meas = &log.v[n_train..];
    let constant = vec![log.v[last_train]; test_ref.len()];
    let est = predictor.estimates();
    let thesis_mode = ThesisMode {
        rmse: rmse(test_ref, &at_positions),
        nrmse: nrmse(test_ref, &at_positions),
        rmse_vs_measured: rmse(test_meas, &at_positions),
        nrmse_vs_measured: nrmse(test_meas, &at_positions),
        constant_rmse: rmse(test_ref, &constant),
        constant_nrmse: nrmse(test_ref, &constant),
        trained_at_split: predictor.is_trained(),
        v_cc: est.v_cc,
        v_dhsc: est.v_dhsc,
    };

    // Horizon mode: online, a fresh prediction every test second.
    let horizon = Horizon {
        length_s: horizon_s,
        dt: 1.0,
    };
    let points = horizon.points();
    let mut sq = vec![0.0; points];
    let mut sq_const = vec![0.0; points];
    let mut count = vec![0usize; points];
    let (mut sum_ref, mut sum_ref2) = (0.0, 0.0);
    let (mut predictions, mut trained) = (0usize, 0usize);
    let mut next_t = f64::NEG_INFINITY;
    let mut right_time = 0.0;
    // Band coverage: points within 1 and 2 std, sum of std, points with a band.
    let (mut within1, mut within2, mut sum_std, mut band_points) = (0usize, 0usize, 0.0, 0usize);
    let mut class_time = 0.0;
    let mut named_any = false;
    for i in n_train..log.len() {
        let o = obs(i);
        predictor.observe(&o);
        if let Some(truth) = &log.controller {
            let dt = if i + 1 < log.len() {
                log.t[i + 1] - log.t[i]
            } else {
                0.0
            };
            class_time += dt;
            let named = predictor.estimates().controller;
            named_any |= named.is_some();
            if named == Some(truth[i]) {
                right_time += dt;
            }
        }
        if o.t + 1e-9 < next_t {
            continue;
        }
        next_t = o.t + 1.0;
        let traj = predictor.predict(&horizon);
        predictions += 1;
        trained += predictor.is_trained() as usize;
        for k in 1..points.min(traj.len()) {
            let tk = traj.t[k];
            if tk > t_end {
                break;
            }
            let r = interp(&log.t, reference, tk);
            sq[k] += (traj.v[k] - r).powi(2);
            sq_const[k] += (o.v - r).powi(2);
            if let Some(sd) = traj.std.as_ref().and_then(|sd| sd.get(k)) {
                let e = (traj.v[k] - r).abs();
                within1 += usize::from(e <= *sd);
                within2 += usize::from(e <= 2.0 * sd);
                sum_std += sd;
                band_points += 1;
            }
            count[k] += 1;
            sum_ref += r;
            sum_ref2 += r * r;
        }
    }
    let step_rmse = |sq: &[f64], k: usize| {
        if count[k] > 0 {
            (sq[k] / count[k] as f64).sqrt()
        } else {
            f64::NAN
        }
    };
    let range_rmse = |sq: &[f64], a: usize, b: usize| {
        let b = b.min(points - 1);
        let n: usize = count[a..=b].iter().sum();
        if n == 0 {
            return f64::NAN;
        }
        (sq[a..=b].iter().sum::<f64>() / n as f64).sqrt()
    };
    let steps: Vec<StepError> = REPORTED_STEPS
        .iter()
        .filter(|&&s| s <= horizon_s + 1e-9)
        .map(|&s| {
            let k = (s / horizon.dt).round() as usize;
            StepError {
                step_s: s,
                rmse: step_rmse(&sq, k),
                constant_rmse: step_rmse(&sq_const, k),
                samples: count[k],
            }
        })
        .collect();
    let n_all: usize = count.iter().sum();
    let mean_ref = sum_ref / n_all.max(1) as f64;
    let spread = (sum_ref2 / n_all.max(1) as f64 - mean_ref * mean_ref)
        .max(0.0)
        .sqrt();
    let all = range_rmse(&sq, 1, points - 1);
    let all_const = range_rmse(&sq_const, 1, points - 1);
    let k60 = (60.0 / horizon.dt).round() as usize;
    let (r60, c60) = if k60 < points {
        (
            range_rmse(&sq, k60, points - 1),
            range_rmse(&sq_const, k60, points - 1),
        )
    } else {
        (f64::NAN, f64::NAN)
    };
    let horizon_mode = HorizonMode {
        horizon_s,
        predictions,
        trained_fraction: trained as f64 / predictions.max(1) as f64,
        steps,
        rmse: all,
        nrmse: 1.0 - all / spread,
        constant_rmse: all_const,
        constant_nrmse: 1.0 - all_const / spread,
        rmse_60_150: r60,
        constant_rmse_60_150: c60,
        gain_60_150: 1.0 - r60 / c60,
        rmse_by_step: (1..points).map(|k| step_rmse(&sq, k)).collect(),
        constant_rmse_by_step: (1..points).map(|k| step_rmse(&sq_const, k)).collect(),
        band: (band_points > 0).then(|| BandCoverage {
            within_1_std: within1 as f64 / band_points as f64,
            within_2_std: within2 as f64 / band_points as f64,
            mean_std: sum_std / band_points as f64,
            points: band_points,
        }),
    };
    // Only predictors that name a controller (auto) are scored as classifiers.
    let classifier = named_any.then_some(Classifier {
        fraction_correct: right_time / class_time.max(1e-12),
        test_time_s: class_time,
    });
    Ok(EvaluationReport {
        predictor: predictor.name().to_string(),
        log: String::new(),
        road: String::new(),
        train_until_s: train_until,
        train_samples: n_train,
        test_samples: log.len() - n_train,
        reference: if log.true_v.is_some() {
            "true_speed_mps"
        } else {
            "speed_mps"
        },
        thesis_mode,
        horizon_mode,
        classifier,
        plot: None,
        series: Some((log.t[n_train..].to_vec(), test_ref.to_vec(), at_positions)),
    })
}

/// Draws reference vs thesis-mode prediction in km/h along the road (like Figures 5.7 / 5.18),
/// with constant speed from the end of training and the elevation below.
pub fn plot(
    report: &EvaluationReport,
    log: &LeaderLog,
    road: &Road,
    path: &Path,
) -> anyhow::Result<()> {
    use crate::report::plot::{draw, Chart, Figure, Line};
    use crate::report::style::{axis, Role};
    use crate::units::KMH_PER_MPS;
    let Some((t, r, p)) = &report.series else {
        bail!("report has no series to plot");
    };
    let n0 = log.len() - t.len();
    let s_km: Vec<f64> = log.s[n0..].iter().map(|s| s / 1000.0).collect();
    let elevation: Vec<f64> = log.s[n0..].iter().map(|&s| road.elevation(s)).collect();
    let kmh = |v: &[f64]| v.iter().map(|v| v * KMH_PER_MPS).collect::<Vec<f64>>();
    let constant = vec![log.v[n0 - 1]; t.len()];
    let title = format!(
        "{}: thesis-mode prediction after training until {} s (RMSE {:.2} km/h, NRMSE {:.3})",
        report.predictor,
        report.train_until_s,
        report.thesis_mode.rmse * KMH_PER_MPS,
        report.thesis_mode.nrmse
    );
    let predictor = Role::Predictor.style();
    draw(
        path,
        &Figure {
            title,
            x_label: axis::DISTANCE_KM.to_string(),
            charts: vec![
                Chart::new(
                    axis::SPEED_KMH,
                    vec![
                        Line::styled("leader (reference)", Role::Leader.style(), &s_km, &kmh(r)),
                        Line::styled(
                            "constant-speed prediction",
                            Role::Constant.style(),
                            &s_km,
                            &kmh(&constant),
                        ),
                        Line::styled(
                            format!("prediction, {}", report.predictor),
                            predictor,
                            &s_km,
                            &kmh(p),
                        ),
                    ],
                ),
                Chart::elevation(&s_km, &elevation),
            ],
            verticals: Vec::new(),
        },
    )
}

/// Horizon mode's RMSE over the prediction step (how far ahead), the predictor against constant
/// speed, in km/h.
pub fn plot_horizon(report: &EvaluationReport, path: &Path) -> anyhow::Result<()> {
    use crate::report::plot::{draw, Chart, Figure, Line};
    use crate::report::style::Role;
    use crate::units::KMH_PER_MPS;
    let h = &report.horizon_mode;
    let steps: Vec<f64> = (1..=h.rmse_by_step.len()).map(|k| k as f64).collect();
    let kmh = |v: &[f64]| v.iter().map(|v| v * KMH_PER_MPS).collect::<Vec<f64>>();
    let title = format!(
        "{}: horizon-mode error by prediction step, {} predictions (60-150 s: {:.2} vs {:.2} km/h)",
        report.predictor,
        h.predictions,
        h.rmse_60_150 * KMH_PER_MPS,
        h.constant_rmse_60_150 * KMH_PER_MPS
    );
    draw(
        path,
        &Figure {
            title,
            x_label: "prediction step (time ahead) [s]".to_string(),
            charts: vec![Chart::new(
                "RMSE of the predicted speed [km/h]",
                vec![
                    Line::styled(
                        "constant-speed prediction",
                        Role::Constant.style(),
                        &steps,
                        &kmh(&h.constant_rmse_by_step),
                    ),
                    Line::styled(
                        format!("prediction, {}", report.predictor),
                        Role::Predictor.style(),
                        &steps,
                        &kmh(&h.rmse_by_step),
                    ),
                ],
            )
            .from_zero()
            .with_height(420)],
            verticals: Vec::new(),
        },
    )
}

/// Loads and checks the log and the road and scores the predictor (`evaluate` without its
/// files; `args.out` is not used).
pub fn score(args: &EvaluateArgs) -> anyhow::Result<(EvaluationReport, LeaderLog, Arc<Road>)> {
    let road = Arc::new(Road::from_csv(&args.road)?);
    let text = std::fs::read_to_string(&args.log)
        .with_context(|| format!("{}: cannot read leader log", args.log.display()))?;
    let log = LeaderLog::parse(&text, &args.log)?;
    let lines = data_lines(&text);
    log.check_on_road_lines(&road, &args.log, |i| lines.get(i).copied().unwrap_or(0))?;
    let mut predictor = predict::make(&args.predictor, road.clone()).map_err(|e| anyhow!(e))?;
    let mut report = evaluate_log(&log, predictor.as_mut(), args.train_until, args.horizon)?;
    report.log = args.log.display().to_string();
    report.road = args.road.display().to_string();
    Ok((report, log, road))
}

/// Writes the thesis-mode free run beside the reference: `t_s,position_m,reference_mps,predicted_mps`.
fn write_thesis_series(
    report: &EvaluationReport,
    log: &LeaderLog,
    path: &Path,
) -> anyhow::Result<()> {
    let Some((t, r, p)) = &report.series else {
        bail!("report has no series to write");
    };
    let n0 = log.len() - t.len();
    let mut out = String::from("t_s,position_m,reference_mps,predicted_mps\n");
    for (k, ((t, r), p)) in t.iter().zip(r).zip(p).enumerate() {
        out.push_str(&format!("{t},{:.2},{r:.4},{p:.4}\n", log.s[n0 + k]));
    }
    std::fs::write(path, out).with_context(|| format!("{}: cannot write", path.display()))
}

/// The `evaluate` command: loads, checks, scores, writes `DIR/evaluation.json`,
/// `DIR/evaluation.svg` (speed along the road), `DIR/evaluation_thesis.csv` (the same as data)
/// and `DIR/evaluation_horizon.svg` (RMSE by step).
pub fn run(args: &EvaluateArgs) -> anyhow::Result<EvaluationReport> {
    let (mut report, log, road) = score(args)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create output directory", args.out.display()))?;
    let svg = args.out.join("evaluation.svg");
    plot(&report, &log, &road, &svg)?;
    plot_horizon(&report, &args.out.join("evaluation_horizon.svg"))?;
    report.plot = Some(svg.display().to_string());
    write_thesis_series(&report, &log, &args.out.join("evaluation_thesis.csv"))?;
    let json = args.out.join("evaluation.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("{}: cannot write", json.display()))?;
    Ok(report)
}
