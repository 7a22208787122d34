//! Identification studies: `study greybox` (section 3.4 of the thesis) and `study blackbox`
//! (ARX vs the switched predictors, chapter 4 vs section 5.2), plus the leader-log generator they
//! and the tests use.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::cmd::progress_bar;
use crate::control::{self, ControllerKind, CruiseControl, SetSpeeds, TargetController};
use crate::evaluate::{evaluate_log, EvaluationReport, LeaderLog};
use crate::predict::switched_arx::SwitchedArxConfig;
use crate::predict::{self, ArxPredictor, Predictor, SwitchedArx};
use crate::report::{ensure_dir, write_csv, write_json};
use crate::road::Road;
use crate::sim::{run_leader, Clock};
use crate::sysid::least_squares::{condition_number, least_squares};
use crate::vehicle::{presets, Truck, TruckParams};

/// How a leader log is produced from a simulated leader.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderLogOptions {
    /// Simulation step [s].
    pub dt: f64,
    /// Logging period [s].
    pub log_every_s: f64,
    /// Radar speed noise std [m/s] (thesis: 0.125) and position noise std [m].
    pub speed_noise_std: f64,
    pub position_noise_std: f64,
    pub seed: u64,
    /// Stop after this time [s] (or at the end of the road).
    pub max_duration_s: f64,
}

impl Default for LeaderLogOptions {
    fn default() -> Self {
        LeaderLogOptions {
            dt: 0.1,
            log_every_s: 1.0,
            speed_noise_std: 0.125,
            position_noise_std: 0.1,
            seed: 1,
            max_duration_s: 20_000.0,
        }
    }
}

/// Simulates a leader over the whole road (from its start at v_CC) and logs it as the observer
/// would see it: every `log_every_s`, position and speed with Gaussian measurement noise.
pub fn simulate_leader_log(
    road: &Road,
    params: TruckParams,
    controller: &mut dyn TargetController,
    speeds: SetSpeeds,
    opts: &LeaderLogOptions,
) -> LeaderLog {
    let clock = Clock {
        dt: opts.dt,
        duration_s: opts.max_duration_s,
        distance_m: road.length() - 20.0,
    };
    let run = run_leader(
        road,
        params,
        controller,
        road.start(),
        speeds.v_cc,
        &clock,
        |_| {},
    );
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let noise = |std: f64, rng: &mut ChaCha8Rng| {
        if std > 0.0 {
            Normal::new(0.0, std).map(|n| n.sample(rng)).unwrap_or(0.0)
        } else {
            0.0
        }
    };
    let mut log = LeaderLog {
        true_v: Some(Vec::new()),
        controller: Some(Vec::new()),
        ..Default::default()
    };
    let every = (opts.log_every_s / opts.dt).round().max(1.0) as usize;
    for x in run.samples.iter().step_by(every) {
        log.t.push(x.t);
        log.s
            .push((x.s + noise(opts.position_noise_std, &mut rng)).clamp(road.start(), road.end()));
        log.v.push(x.v + noise(opts.speed_noise_std, &mut rng));
        log.true_v.as_mut().unwrap().push(x.v);
        log.controller.as_mut().unwrap().push(run.controller);
    }
    log
}

/// The bundled 108 km VECTO long-haul profile, as an absolute path: the studies' default road,
/// so they run from any directory.
pub fn bundled_long_haul_road() -> PathBuf {
    crate::scenario::bundled("scenarios/roads/vecto301_long_haul_10m.csv")
}

/// Default output directory of the studies.
pub const DEFAULT_OUT: &str = "out/study";

/// The acceptance scenario: the 108 km VECTO long-haul road, vecto40t, v_CC 80 / v_DHSC 84 km/h.
pub fn long_haul_road(manifest_dir: &Path) -> anyhow::Result<Road> {
    Ok(Road::from_csv(
        manifest_dir.join("scenarios/roads/vecto301_long_haul_10m.csv"),
    )?)
}

/// A leader on `road` with the acceptance set-up: vecto40t, v_CC 80 / v_DHSC 84 km/h, 1 s log.
pub fn default_leader(road: &Road, kind: ControllerKind, seed: u64) -> LeaderLog {
    vecto40t_leader(road, kind, SetSpeeds::default(), seed)
}

/// A vecto40t leader on `road` driven by `kind` at `speeds`, logged every 1 s with the
/// thesis' radar noise.
pub fn vecto40t_leader(
    road: &Road,
    kind: ControllerKind,
    speeds: SetSpeeds,
    seed: u64,
) -> LeaderLog {
    let mut c = control::make(kind, speeds);
    simulate_leader_log(
        road,
        presets::vecto40t(),
        c.as_mut(),
        speeds,
        &LeaderLogOptions {
            seed,
            ..Default::default()
        },
    )
}

// ---------------------------------------------------------------------------------------------
// study greybox

#[derive(Debug, Clone, clap::Args)]
pub struct GreyboxArgs {
    /// Road profile (the thesis used Södertälje-Norrköping; we use the VECTO long-haul road).
    #[arg(long, default_value_os_t = bundled_long_haul_road())]
    pub road: PathBuf,
    /// Output directory for greybox.csv and greybox.json.
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// Radar speed noise std of the noisy cases [m/s].
    #[arg(long, default_value_t = 0.125)]
    pub noise: f64,
    /// Sampling period [s].
    #[arg(long, default_value_t = 0.5)]
    pub sample_s: f64,
    /// Data length [s].
    #[arg(long, default_value_t = 1200.0)]
    pub duration_s: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Start position [m]: 45 km into the long-haul road the grades stay within about 2 %, which
    /// the thesis truck (single top gear) climbs at cruise speed, like the thesis' road.
    #[arg(long, default_value_t = 45_000.0)]
    pub start_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct GreyboxCase {
    pub name: &'static str,
    pub closed_loop: bool,
    pub noise_std: f64,
    /// Relative errors of k_e, k_a, k_r, k_g.
    pub relative_errors: [f64; 4],
    /// Condition number of the (column-scaled) regressor matrix.
    pub condition_number: f64,
    /// Round-off bound: condition number x machine epsilon.
    pub roundoff_bound: f64,
    /// 1 - |cosine| of the angle between the drag (-v^2) and rolling-resistance (-cos alpha)
    /// columns: 0 when they are collinear and the regression cannot tell them apart.
    pub drag_rolling_separation: f64,
    /// Correlation of the engine-torque and gravity (-sin alpha) columns.
    pub torque_gravity_correlation: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct GreyboxStudy {
    pub cases: Vec<GreyboxCase>,
    pub explanation: String,
}

impl std::fmt::Display for GreyboxStudy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "Grey-box least squares (section 3.4): relative errors of the estimated coefficients"
        )?;
        writeln!(
            f,
            "{:<38} {:>10} {:>10} {:>10} {:>10} {:>10} {:>12} {:>10}",
            "case", "k_e", "k_a", "k_r", "k_g", "cond", "1-|cos| a,r", "corr e,g"
        )?;
        for c in &self.cases {
            let e = c.relative_errors;
            writeln!(
                f,
                "{:<38} {:>10.1e} {:>10.1e} {:>10.1e} {:>10.1e} {:>10.1e} {:>12.1e} {:>10.2}",
                c.name,
                e[0],
                e[1],
                e[2],
                e[3],
                c.condition_number,
                c.drag_rolling_separation,
                c.torque_gravity_correlation
            )?;
        }
        writeln!(f)?;
        write!(f, "{}", self.explanation)
    }
}

/// Data of one greybox case: speed samples (possibly noisy), positions, known torque.
struct GreyboxData {
    v: Vec<f64>,
    /// Whether the truck was moving over the step that starts at the sample: (3.11) does not
    /// describe a stopped truck (the thesis truck in its single gear stalls on the steepest climbs).
    moving: Vec<bool>,
    s: Vec<f64>,
    torque: Vec<f64>,
}

/// Simulates (3.11) for the thesis truck (Table 3.2) with forward Euler at the sampling period,
/// the torque held over each period. This is the model structure the regression assumes, so the
/// backward-difference acceleration is exact and noise-free estimates must be exact to round-off.
fn greybox_data(road: &Road, closed_loop: bool, args: &GreyboxArgs, noise: f64) -> GreyboxData {
    let p = presets::thesis();
    let (ke, ka, kr, kg, m) = (p.k_e(0), p.k_a(), p.k_r(), p.k_g(), p.m_tot(0));
    let dt = args.sample_s;
    let speeds = SetSpeeds::default();
    let mut cc = CruiseControl::new(speeds);
    let start = args.start_m.clamp(road.start(), road.end());
    let mut truck = Truck::new(p.clone(), start, speeds.v_cc);
    let n = (args.duration_s / dt).round() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let normal = Normal::new(0.0, noise.max(1e-300)).expect("valid std");
    let (mut s, mut v) = (start, speeds.v_cc);
    let mut data = GreyboxData {
        v: Vec::with_capacity(n + 1),
        moving: Vec::with_capacity(n + 1),
        s: Vec::with_capacity(n + 1),
        torque: Vec::with_capacity(n + 1),
    };
    for k in 0..=n {
        let te = if closed_loop {
            truck.s = s;
            truck.v = v;
            let cmd = cc.command(&truck, road, k as f64 * dt, dt);
            // Brakes are counted as engine torque, as in the thesis' simulation (3.3).
            cmd.engine_torque_nm
                .clamp(p.coast_torque(v, 0), p.max_torque(v, 0))
                - cmd.brake_force_n.min(p.max_brake_force(v)) / ke
        } else {
            2500.0
        };
        let noisy = if noise > 0.0 {
            v + normal.sample(&mut rng)
        } else {
            v
        };
        data.v.push(noisy);
        data.s.push(s);
        data.torque.push(te);
        let alpha = road.angle(s);
        let a = (ke * te - ka * v * v - kr * alpha.cos() - kg * alpha.sin()) / m;
        s += v * dt;
        let next = v + a * dt;
        data.moving.push(v > 0.0 && next > 0.0);
        v = next.max(0.0);
    }
    data
}

fn greybox_case(
    road: &Road,
    name: &'static str,
    closed_loop: bool,
    noise: f64,
    args: &GreyboxArgs,
) -> anyhow::Result<GreyboxCase> {
    let p = presets::thesis();
    let m = p.m_tot(0);
    let truth = [p.k_e(0) / m, p.k_a() / m, p.k_r() / m, p.k_g() / m];
    let d = greybox_data(road, closed_loop, args, noise);
    let idx: Vec<usize> = (0..d.v.len() - 1).filter(|&r| d.moving[r]).collect();
    let rows = idx.len();
    // (3.13)-(3.15): a = theta . (T_e, -v^2, -cos alpha, -sin alpha), acceleration by backward Euler.
    let phi = DMatrix::from_fn(rows, 4, |i, c| {
        let r = idx[i];
        let (v, alpha) = (d.v[r], road.angle(d.s[r]));
        match c {
            0 => d.torque[r],
            1 => -v * v,
            2 => -alpha.cos(),
            _ => -alpha.sin(),
        }
    });
    let y = DVector::from_fn(rows, |i, _| (d.v[idx[i] + 1] - d.v[idx[i]]) / args.sample_s);
    // Column scaling so that the solver's accuracy is not limited by the units of the regressors.
    let scale: Vec<f64> = (0..4).map(|c| phi.column(c).norm()).collect();
    let scaled = DMatrix::from_fn(rows, 4, |r, c| phi[(r, c)] / scale[c]);
    let theta = least_squares(&scaled, &y)?;
    let mut rel = [0.0; 4];
    for i in 0..4 {
        rel[i] = ((theta[i] / scale[i]) - truth[i]).abs() / truth[i].abs();
    }
    let cond = condition_number(&scaled);
    let cosine = |a: usize, b: usize| {
        let (x, y) = (phi.column(a), phi.column(b));
        x.dot(&y) / (x.norm() * y.norm())
    };
    let centred_correlation = |a: usize, b: usize| {
        let (x, y) = (phi.column(a), phi.column(b));
        let (x, y) = (x.add_scalar(-x.mean()), y.add_scalar(-y.mean()));
        let d = x.norm() * y.norm();
        if d > 0.0 {
            x.dot(&y) / d
        } else {
            0.0
        }
    };
    Ok(GreyboxCase {
        name,
        closed_loop,
        noise_std: noise,
        relative_errors: rel,
        condition_number: cond,
        roundoff_bound: cond * f64::EPSILON,
        drag_rolling_separation: 1.0 - cosine(1, 2).abs(),
        torque_gravity_correlation: centred_correlation(0, 3),
    })
}

/// Separation (1 - |cos|) of the drag and rolling-resistance columns below which they count
/// as collinear: 1e-3 is an angle of 0.045 rad between them, which amplifies errors in the split
/// between the two coefficients about 1 / 0.045 = 22 times.
const COLLINEAR_SEPARATION: f64 = 1e-3;
/// Correlation of the torque and gravity columns above which the controller counts as tying
/// the engine to the grade.
const STRONG_CORRELATION: f64 = 0.9;

/// What the four cases show, from their measurements: the round-off of the noise-free cases, the
/// acceleration noise of the noisy ones, and the collinearity of the closed-loop regressors.
fn greybox_explanation(cases: &[GreyboxCase], args: &GreyboxArgs) -> String {
    let worst = |c: &GreyboxCase| c.relative_errors.iter().copied().fold(0.0, f64::max);
    let mut out = String::new();
    for c in cases.iter().filter(|c| c.noise_std == 0.0) {
        out += &format!(
            "{}: largest relative error {:.1e}, round-off (cond x eps) {:.1e}: the data come from \
             the very model the regression assumes.\n",
            c.name,
            worst(c),
            c.roundoff_bound
        );
    }
    if args.noise > 0.0 {
        out += &format!(
            "With {} m/s radar noise the backward-difference acceleration carries noise of \
             {:.2} m/s^2 (noise x sqrt 2 / {} s), and v^2 in the regressor is noisy too (errors in \
             variables bias least squares).\n",
            args.noise,
            args.noise * 2f64.sqrt() / args.sample_s,
            args.sample_s
        );
    }
    let open = cases.iter().find(|c| !c.closed_loop);
    if let Some(cl) = cases.iter().find(|c| c.closed_loop) {
        let sep = cl.drag_rolling_separation;
        if sep < COLLINEAR_SEPARATION {
            out += &format!(
                "In closed loop the cruise control keeps v near v_CC and cos(alpha) ~ 1: the drag \
                 and rolling-resistance columns are collinear to 1 - |cos| = {sep:.1e}{}, so their \
                 contributions cannot be separated (thesis 3.6).\n",
                open.map_or(String::new(), |o| format!(
                    " (open loop {:.1e})",
                    o.drag_rolling_separation
                ))
            );
        }
        if cl.torque_gravity_correlation.abs() > STRONG_CORRELATION {
            out += &format!(
                "The controller also follows the grade with T_e: the engine and gravity columns \
                 correlate at {:.2}.\n",
                cl.torque_gravity_correlation
            );
        }
    }
    if let Some(noisy_cl) = cases.iter().find(|c| c.closed_loop && c.noise_std > 0.0) {
        if worst(noisy_cl) > 1.0 {
            out += &format!(
                "With noisy closed-loop data some coefficient is off by {:.0} %: identifying the \
                 physical coefficients this way is not practical, which motivates the black-box \
                 and switched models of chapters 4 and 5.\n",
                100.0 * worst(noisy_cl)
            );
        }
    }
    wrap(&out, 100)
}

/// `text` with each line broken at spaces to at most `width` characters.
fn wrap(text: &str, width: usize) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let mut len = 0;
        for word in line.split(' ') {
            if len > 0 && len + 1 + word.len() > width {
                out.push('\n');
                len = 0;
            } else if len > 0 {
                out.push(' ');
                len += 1;
            }
            out.push_str(word);
            len += word.len();
        }
        out.push('\n');
    }
    out
}

/// One row of greybox.csv: a case with its four relative errors in their own columns.
#[derive(Serialize)]
struct GreyboxCsvRow<'a> {
    case: &'a str,
    closed_loop: bool,
    noise_std: f64,
    error_k_e: f64,
    error_k_a: f64,
    error_k_r: f64,
    error_k_g: f64,
    condition_number: f64,
    roundoff_bound: f64,
    drag_rolling_separation: f64,
    torque_gravity_correlation: f64,
}

impl GreyboxStudy {
    /// Writes `greybox.csv` (one row per case) and `greybox.json` (with the explanation).
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        ensure_dir(dir)?;
        let rows: Vec<GreyboxCsvRow> = self
            .cases
            .iter()
            .map(|c| {
                let [error_k_e, error_k_a, error_k_r, error_k_g] = c.relative_errors;
                GreyboxCsvRow {
                    case: c.name,
                    closed_loop: c.closed_loop,
                    noise_std: c.noise_std,
                    error_k_e,
                    error_k_a,
                    error_k_r,
                    error_k_g,
                    condition_number: c.condition_number,
                    roundoff_bound: c.roundoff_bound,
                    drag_rolling_separation: c.drag_rolling_separation,
                    torque_gravity_correlation: c.torque_gravity_correlation,
                }
            })
            .collect();
        write_csv(&dir.join("greybox.csv"), &rows)?;
        write_json(&dir.join("greybox.json"), self)
    }
}

/// The four cases of section 3.4 (Tables 3.3-3.6), written to `args.out`.
pub fn greybox(args: &GreyboxArgs) -> anyhow::Result<GreyboxStudy> {
    let road = Road::from_csv(&args.road)?;
    let cases = vec![
        greybox_case(
            &road,
            "constant torque, open loop, noise free",
            false,
            0.0,
            args,
        )?,
        greybox_case(
            &road,
            "constant torque, open loop, noisy",
            false,
            args.noise,
            args,
        )?,
        greybox_case(
            &road,
            "cruise control, closed loop, noise free",
            true,
            0.0,
            args,
        )?,
        greybox_case(
            &road,
            "cruise control, closed loop, noisy",
            true,
            args.noise,
            args,
        )?,
    ];
    let explanation = greybox_explanation(&cases, args);
    let study = GreyboxStudy { cases, explanation };
    study.write(&args.out)?;
    Ok(study)
}

// ---------------------------------------------------------------------------------------------
// study blackbox

#[derive(Debug, Clone, clap::Args)]
pub struct BlackboxArgs {
    /// Road profile.
    #[arg(long, default_value_os_t = bundled_long_haul_road())]
    pub road: PathBuf,
    /// Output directory for blackbox.csv and blackbox.json.
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// Train on the first seconds.
    #[arg(long, default_value_t = 1200.0)]
    pub train_until: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BlackboxRow {
    pub leader: ControllerKind,
    pub predictor: String,
    pub thesis_rmse: f64,
    pub thesis_nrmse: f64,
    pub horizon_rmse_60_150: f64,
    pub constant_rmse_60_150: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BlackboxStudy {
    pub train_until_s: f64,
    pub rows: Vec<BlackboxRow>,
}

impl std::fmt::Display for BlackboxStudy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "Black box vs switched predictors, train on t < {} s, test on the rest (thesis mode: NRMSE (4.7))",
            self.train_until_s
        )?;
        writeln!(
            f,
            "{:<7} {:<26} {:>10} {:>8} {:>16} {:>16}",
            "leader", "predictor", "RMSE m/s", "NRMSE", "RMSE 60-150 s", "constant 60-150"
        )?;
        for r in &self.rows {
            writeln!(
                f,
                "{:<7} {:<26} {:>10.3} {:>8.3} {:>16.3} {:>16.3}",
                r.leader.as_str(),
                r.predictor,
                r.thesis_rmse,
                r.thesis_nrmse,
                r.horizon_rmse_60_150,
                r.constant_rmse_60_150
            )?;
        }
        Ok(())
    }
}

/// The predictors compared by `study blackbox`, with a label each.
pub fn blackbox_predictors(road: &Arc<Road>) -> Vec<(String, Box<dyn Predictor>)> {
    let mut out: Vec<(String, Box<dyn Predictor>)> = vec![
        ("arx".into(), Box::new(ArxPredictor::new(road.clone()))),
        (
            "switched_arx (thesis 5.2)".into(),
            Box::new(SwitchedArx::with_config(
                road.clone(),
                SwitchedArxConfig::thesis(),
            )),
        ),
        (
            "switched_arx".into(),
            Box::new(SwitchedArx::new(road.clone())),
        ),
    ];
    for name in ["switched_greybox", "auto"] {
        if let Ok(p) = predict::make(name, road.clone()) {
            out.push((name.into(), p));
        }
    }
    out
}

pub fn score(
    log: &LeaderLog,
    p: &mut dyn Predictor,
    train_until: f64,
) -> anyhow::Result<EvaluationReport> {
    evaluate_log(log, p, train_until, 150.0)
}

/// ARX vs switched predictors on CC and LACC leaders of the long-haul scenario, same split;
/// writes `blackbox.csv` and `blackbox.json` to `args.out`.
pub fn blackbox(args: &BlackboxArgs) -> anyhow::Result<BlackboxStudy> {
    let road = Arc::new(Road::from_csv(&args.road)?);
    let kinds = [ControllerKind::Cc, ControllerKind::Lacc];
    let bar = progress_bar(
        "study blackbox",
        (kinds.len() * blackbox_predictors(&road).len()) as u64,
    );
    let mut rows = Vec::new();
    for kind in kinds {
        let log = default_leader(&road, kind, args.seed);
        for (label, mut p) in blackbox_predictors(&road) {
            let r = score(&log, p.as_mut(), args.train_until)?;
            bar.inc(1);
            rows.push(BlackboxRow {
                leader: kind,
                predictor: label,
                thesis_rmse: r.thesis_mode.rmse,
                thesis_nrmse: r.thesis_mode.nrmse,
                horizon_rmse_60_150: r.horizon_mode.rmse_60_150,
                constant_rmse_60_150: r.horizon_mode.constant_rmse_60_150,
            });
        }
    }
    bar.finish_and_clear();
    let study = BlackboxStudy {
        train_until_s: args.train_until,
        rows,
    };
    ensure_dir(&args.out)?;
    write_csv(&args.out.join("blackbox.csv"), &study.rows)?;
    write_json(&args.out.join("blackbox.json"), &study)?;
    Ok(study)
}
