//! The `compare` command (the thesis' Table 5.3): the same leader, the same seed, and the MPC
//! follower fed three ways — the constant-speed assumption, a predictor, and perfect information.

use std::path::Path;
use std::sync::Arc;

use indicatif::ProgressBar;
use rayon::prelude::*;
use serde::Serialize;

use super::simulate::{elevation_chart, gap_levels, PlotColumns, MEAN};
use crate::control::ControllerKind;
use crate::follow::{FollowerController, FollowerInput};
use crate::mpc::{FallbackReason, MpcFollower};
use crate::predict::{AfterTraining, ConstantSpeed, PerfectInformation, Predictor, Trajectory};
use crate::report::plot::{self, Bar, BarChart, Chart, Figure, Line, Mark};
use crate::report::style::{axis, Role};
use crate::report::{ensure_dir, write_json};
use crate::road::Road;
use crate::scenario::Scenario;
use crate::sim::{FollowerRun, LeaderGain, LeaderRun};
use crate::sysid::stats;
use crate::vehicle::{Command, Truck};

/// How the follower's MPC learns the leader's future.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    Constant,
    Predictor,
    Perfect,
}

impl Mode {
    pub const ALL: [Mode; 3] = [Mode::Constant, Mode::Predictor, Mode::Perfect];

    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Constant => "constant",
            Mode::Predictor => "predictor",
            Mode::Perfect => "perfect",
        }
    }

    /// The mode's look in every figure.
    pub fn role(self) -> Role {
        match self {
            Mode::Constant => Role::Constant,
            Mode::Predictor => Role::Predictor,
            Mode::Perfect => Role::Perfect,
        }
    }
}

/// Wraps a follower to record its predictions' errors against the truth and its solve times.
struct Recorder<'a> {
    inner: MpcFollower,
    /// Predictions made before this time are the shared constant-speed warm-up; not scored.
    scored_from_t: f64,
    leader: &'a LeaderRun,
    truth_t: Vec<f64>,
    sq_error: f64,
    points: usize,
    solve_ms: Vec<f64>,
    /// Per control step: time and the reason the safety law drove (None: the QP plan).
    fallbacks: Vec<(f64, Option<FallbackReason>)>,
    /// Metres driven, shared by the modes running in parallel; `counted_m` is this mode's part.
    progress: &'a ProgressBar,
    counted_m: u64,
}

impl<'a> Recorder<'a> {
    fn record(&mut self, p: &Trajectory) {
        if p.t.first().is_none_or(|&t0| t0 < self.scored_from_t) {
            return;
        }
        let dt = self.leader.samples.get(1).map(|s| s.t).unwrap_or(1.0);
        for (t, v) in p.t.iter().zip(&p.v) {
            let k = (t / dt).round() as usize;
            if k < self.leader.samples.len() && (self.truth_t[k] - t).abs() < 0.5 * dt {
                self.sq_error += (v - self.leader.samples[k].v).powi(2);
                self.points += 1;
            }
        }
    }
}

impl FollowerController for Recorder<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn command(&mut self, input: &FollowerInput, truck: &Truck, road: &Road, dt: f64) -> Command {
        let solves = self.inner.solve_times_ms().len();
        let cmd = self.inner.command(input, truck, road, dt);
        if self.inner.solve_times_ms().len() > solves {
            self.solve_ms
                .extend_from_slice(&self.inner.solve_times_ms()[solves..]);
            let p = self.inner.leader_prediction().clone();
            self.record(&p);
        }
        self.fallbacks.push((input.t, self.inner.status().fallback));
        let driven = truck.s.max(0.0) as u64;
        self.progress.inc(driven.saturating_sub(self.counted_m));
        self.counted_m = self.counted_m.max(driven);
        cmd
    }
}

/// One row of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct ModeResult {
    pub mode: Mode,
    pub predictor: String,
    pub fuel_kg: f64,
    pub fuel_l_per_100km: f64,
    #[serde(rename = "engine_work_J")]
    pub engine_work_j: f64,
    #[serde(rename = "brake_energy_J")]
    pub brake_energy_j: f64,
    pub min_gap_m: f64,
    pub mean_gap_m: f64,
    pub collisions: usize,
    /// RMSE of the leader speed predictions the MPC used, over all horizon points [m/s].
    pub prediction_rmse_mps: f64,
    pub mpc_solve_ms_median: f64,
    pub mpc_solve_ms_p99: f64,
    /// (fuel_constant - fuel_mode) / fuel_constant, over the whole trip.
    pub fuel_saving_vs_constant: f64,
    /// Fuel after the training period (`train_until_s`), where the modes differ [kg].
    pub test_fuel_kg: f64,
    /// (test_fuel_constant - test_fuel_mode) / test_fuel_constant: the thesis' Table 5.3 figure.
    pub test_saving_vs_constant: f64,
    pub distance_m: f64,
    /// Control steps driven by the safety law instead of the QP plan, and the total.
    pub fallback_steps: usize,
    pub control_steps: usize,
    /// Simulated time; the same for every mode (the run stops with the leader) [s].
    pub duration_s: f64,
    /// Fuel and trip time over the distance every mode drove.
    pub equal_distance: EqualDistance,
    /// The leader's fuel alone and with this mode's follower behind it (the same as alone
    /// without drafting); every follower drove behind the same leader run, the one alone.
    pub leader: LeaderGain,
    /// Per control step: time and why the safety law drove (None: the QP plan).
    #[serde(skip)]
    pub fallback_log: Vec<(f64, Option<FallbackReason>)>,
}

/// One mode over a distance shared by all modes. The followers end at different positions (one
/// that lags ends behind), so each is counted from its start up to the first sample at which its
/// front reaches the position where the least advanced follower ended; the test part starts at
/// the follower's position at `train_until_s`, the same for every mode since they drive alike
/// until then.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct EqualDistance {
    pub distance_m: f64,
    /// Time to drive `distance_m` [s].
    pub trip_time_s: f64,
    pub fuel_kg: f64,
    pub fuel_l_per_100km: f64,
    /// From the end of training to the common end [m].
    pub test_distance_m: f64,
    pub test_time_s: f64,
    pub test_fuel_kg: f64,
    /// NaN (null in JSON) when the run ends before the training does.
    pub test_fuel_l_per_100km: f64,
    /// (constant - mode) / constant over the test distance.
    pub test_saving_vs_constant: f64,
}

impl EqualDistance {
    /// `run` from `s_train` (reached at `t_train`) to `s_end`.
    fn of(run: &FollowerRun, dt: f64, t_train: f64, s_end: f64) -> EqualDistance {
        let Some(first) = run.samples.first() else {
            return EqualDistance::default();
        };
        let end = run
            .samples
            .iter()
            .position(|x| x.own.s >= s_end - 1e-9)
            .unwrap_or(run.samples.len() - 1);
        let train = run
            .samples
            .iter()
            .position(|x| x.own.t >= t_train - 1e-9)
            .unwrap_or(run.samples.len() - 1)
            .min(end);
        let fuel = |a: usize, b: usize| {
            run.samples[a..b]
                .iter()
                .map(|x| x.own.fuel_rate_gps * dt)
                .sum::<f64>()
                / 1000.0
        };
        let (s0, st, se) = (
            first.own.s,
            run.samples[train].own.s,
            run.samples[end].own.s,
        );
        let (fuel_kg, test_fuel_kg) = (fuel(0, end), fuel(train, end));
        let test_l = if se - st > 1.0 {
            crate::units::litres_per_100km(test_fuel_kg, se - st)
        } else {
            f64::NAN
        };
        EqualDistance {
            distance_m: se - s0,
            trip_time_s: run.samples[end].own.t - first.own.t,
            fuel_kg,
            fuel_l_per_100km: crate::units::litres_per_100km(fuel_kg, se - s0),
            test_distance_m: se - st,
            test_time_s: run.samples[end].own.t - run.samples[train].own.t,
            test_fuel_kg,
            test_fuel_l_per_100km: test_l,
            test_saving_vs_constant: 0.0,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct CompareReport {
    pub scenario: String,
    pub leader_controller: ControllerKind,
    pub desired_gap_m: f64,
    pub safe_gap_m: f64,
    pub follower_mass_kg: f64,
    pub leader_mass_kg: f64,
    /// Until then every mode drives with constant-speed predictions and the predictor trains
    /// (thesis 5.3.9: tested from a trained state) [s].
    pub train_until_s: f64,
    /// How far ahead the perfect-information mode knew the leader (`[compare] perfect_reach_s`;
    /// none: the whole horizon) [s].
    pub perfect_reach_s: Option<f64>,
    pub modes: Vec<ModeResult>,
    /// (fuel_constant - fuel_predictor) / (fuel_constant - fuel_perfect). The modes drive alike
    /// until `train_until_s`, so whole-trip and test-period fuel give the same differences.
    pub savings_fraction_of_perfect: f64,
}

impl CompareReport {
    pub fn mode(&self, m: Mode) -> &ModeResult {
        self.modes
            .iter()
            .find(|r| r.mode == m)
            .expect("all modes run")
    }

    pub fn print(&self) {
        println!(
            "{}: {} leader {:.0} t, follower {:.0} t, desired gap {:.0} m, safe gap {:.0} m",
            self.scenario,
            self.leader_controller.as_str().to_uppercase(),
            self.leader_mass_kg / 1000.0,
            self.follower_mass_kg / 1000.0,
            self.desired_gap_m,
            self.safe_gap_m
        );
        println!(
            "{:<10} {:<16} {:>9} {:>8} {:>11} {:>10} {:>8} {:>8} {:>5} {:>9} {:>9} {:>8} {:>12} {:>8}",
            "mode",
            "predictor",
            "fuel kg",
            "L/100km",
            "engine MJ",
            "brake MJ",
            "min gap",
            "mean gap",
            "coll",
            "pred RMSE",
            "solve ms",
            "saving",
            "test saving",
            "fallback"
        );
        for r in &self.modes {
            println!(
                "{:<10} {:<16} {:>9.3} {:>8.2} {:>11.2} {:>10.2} {:>8.2} {:>8.2} {:>5} {:>9.3} {:>9.2} {:>7.2}% {:>11.2}% {:>8}",
                r.mode.as_str(),
                r.predictor,
                r.fuel_kg,
                r.fuel_l_per_100km,
                r.engine_work_j / 1e6,
                r.brake_energy_j / 1e6,
                r.min_gap_m,
                r.mean_gap_m,
                r.collisions,
                r.prediction_rmse_mps,
                r.mpc_solve_ms_median,
                100.0 * r.fuel_saving_vs_constant,
                100.0 * r.test_saving_vs_constant,
                r.fallback_steps
            );
        }
        if self.train_until_s > 0.0 {
            println!(
                "all modes drive with constant-speed predictions for the first {:.0} s while the \
                 predictor trains (thesis 5.3.9); \"test saving\" is over the rest of the trip",
                self.train_until_s
            );
        }
        if let Some(reach) = self.perfect_reach_s {
            println!(
                "\"perfect\" knows the leader only {reach:.0} s ahead and holds its speed there after \
                 ([compare] perfect_reach_s)"
            );
        }
        println!(
            "predictor reaches {:.0} % of the perfect-information saving (thesis: 2.0/3.6 = 56 %)",
            100.0 * self.savings_fraction_of_perfect
        );
        let lead = |m: Mode| self.mode(m).leader;
        if self.modes.iter().any(|r| r.leader.fuel_saving != 0.0) {
            println!(
                "leader fuel: {:.3} kg alone; with the follower behind (drafting) {:.3} / {:.3} / \
                 {:.3} kg (constant / predictor / perfect; its trajectory moved by at most {:.2} m)",
                lead(Mode::Constant).fuel_alone_kg,
                lead(Mode::Constant).fuel_with_follower_kg,
                lead(Mode::Predictor).fuel_with_follower_kg,
                lead(Mode::Perfect).fuel_with_follower_kg,
                self.modes
                    .iter()
                    .map(|r| r.leader.max_position_shift_m)
                    .fold(0.0, f64::max)
            );
        }
    }
}

/// The follower of one mode.
pub fn follower_for(
    sc: &Scenario,
    mode: Mode,
    leader: &LeaderRun,
    road: &Arc<Road>,
) -> anyhow::Result<MpcFollower> {
    let predictor: Box<dyn Predictor> = match mode {
        Mode::Constant => Box::new(ConstantSpeed::new()),
        Mode::Predictor => sc.predictor(road)?,
        Mode::Perfect => {
            let perfect = PerfectInformation::new(Arc::new(leader.truth()));
            Box::new(match sc.raw.compare.perfect_reach_s {
                Some(reach) => perfect.with_reach(reach),
                None => perfect,
            })
        }
    };
    let train_until_s = sc.raw.compare.train_until_s;
    let predictor: Box<dyn Predictor> = if train_until_s > 0.0 {
        Box::new(AfterTraining::new(predictor, train_until_s))
    } else {
        predictor
    };
    Ok(sc.mpc_follower(predictor, road))
}

/// Runs one mode and summarises it.
pub fn run_mode(
    sc: &Scenario,
    leader: &LeaderRun,
    road: &Arc<Road>,
    mode: Mode,
    progress: &ProgressBar,
) -> anyhow::Result<(ModeResult, FollowerRun)> {
    let follower = follower_for(sc, mode, leader, road)?;
    let predictor = match mode {
        Mode::Predictor => sc.raw.follower.predictor.clone(),
        m => m.as_str().to_string(),
    };
    let mut rec = Recorder {
        inner: follower,
        scored_from_t: sc.raw.compare.train_until_s,
        leader,
        truth_t: leader.samples.iter().map(|s| s.t).collect(),
        sq_error: 0.0,
        points: 0,
        solve_ms: Vec::new(),
        fallbacks: Vec::new(),
        progress,
        counted_m: 0,
    };
    let run = sc.follower_run(leader, &mut rec);
    let t = run.totals;
    let train_until_s = sc.raw.compare.train_until_s;
    let test_fuel_kg = run
        .samples
        .iter()
        .filter(|f| f.own.t >= train_until_s)
        .map(|f| f.own.fuel_rate_gps * sc.clock.dt)
        .sum::<f64>()
        / 1000.0;
    let result = ModeResult {
        test_fuel_kg,
        test_saving_vs_constant: 0.0,
        mode,
        predictor,
        fuel_kg: t.totals.fuel_kg,
        fuel_l_per_100km: crate::units::litres_per_100km(t.totals.fuel_kg, t.totals.distance_m),
        engine_work_j: t.totals.engine_work_j,
        brake_energy_j: t.totals.brake_energy_j,
        min_gap_m: t.min_gap_m,
        mean_gap_m: t.mean_gap_m,
        collisions: t.collisions,
        prediction_rmse_mps: (rec.sq_error / rec.points.max(1) as f64).sqrt(),
        mpc_solve_ms_median: stats::median(&rec.solve_ms),
        mpc_solve_ms_p99: stats::p99(&rec.solve_ms),
        fuel_saving_vs_constant: 0.0,
        distance_m: t.totals.distance_m,
        duration_s: t.totals.duration_s,
        equal_distance: EqualDistance::default(),
        leader: LeaderGain::new(leader, leader),
        fallback_steps: rec.fallbacks.iter().filter(|f| f.1.is_some()).count(),
        control_steps: rec.fallbacks.len(),
        fallback_log: rec.fallbacks,
    };
    Ok((result, run))
}

/// Runs the three modes (in parallel) against one leader run.
pub fn compare(
    sc: &Scenario,
    leader: &LeaderRun,
) -> anyhow::Result<(CompareReport, Vec<FollowerRun>)> {
    compare_with_progress(sc, leader, &ProgressBar::hidden())
}

/// [`compare`], counting the metres the three followers drive on `progress`.
pub fn compare_with_progress(
    sc: &Scenario,
    leader: &LeaderRun,
    progress: &ProgressBar,
) -> anyhow::Result<(CompareReport, Vec<FollowerRun>)> {
    let road = Arc::new(sc.road.clone());
    let results: Vec<(ModeResult, FollowerRun)> = Mode::ALL
        .par_iter()
        .map(|&m| run_mode(sc, leader, &road, m, progress))
        .collect::<anyhow::Result<_>>()?;
    let (mut modes, runs): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    let fuel = |m: Mode, modes: &[ModeResult]| modes.iter().find(|r| r.mode == m).unwrap().fuel_kg;
    let base = fuel(Mode::Constant, &modes);
    let perfect = fuel(Mode::Perfect, &modes);
    let pred = fuel(Mode::Predictor, &modes);
    let test_base = modes
        .iter()
        .find(|r| r.mode == Mode::Constant)
        .unwrap()
        .test_fuel_kg;
    let s_end = runs
        .iter()
        .filter_map(|r| r.samples.last())
        .map(|x| x.own.s)
        .fold(f64::INFINITY, f64::min);
    for (r, run) in modes.iter_mut().zip(&runs) {
        r.fuel_saving_vs_constant = (base - r.fuel_kg) / base;
        r.test_saving_vs_constant = (test_base - r.test_fuel_kg) / test_base;
        r.equal_distance = EqualDistance::of(run, sc.clock.dt, sc.raw.compare.train_until_s, s_end);
    }
    let base_l = modes[0].equal_distance.test_fuel_l_per_100km;
    for r in &mut modes {
        let e = &mut r.equal_distance;
        e.test_saving_vs_constant = (base_l - e.test_fuel_l_per_100km) / base_l;
    }
    let report = CompareReport {
        scenario: sc.name.clone(),
        leader_controller: leader.controller,
        desired_gap_m: sc.raw.follower.desired_gap_m,
        safe_gap_m: sc.mpc.safe_gap_m(),
        follower_mass_kg: sc.follower_params.mass_kg,
        leader_mass_kg: sc.leader_params.mass_kg,
        train_until_s: sc.raw.compare.train_until_s,
        perfect_reach_s: sc.raw.compare.perfect_reach_s,
        modes,
        savings_fraction_of_perfect: (base - pred) / (base - perfect),
    };
    Ok((report, runs))
}

/// With drafting, each mode's leader fuel with that mode's follower behind it (`sc`'s own leader
/// driven again, `Scenario::leader_run_ahead_of`); `leader` is the run the followers drove behind.
pub fn add_leader_gains(
    sc: &Scenario,
    leader: &LeaderRun,
    report: &mut CompareReport,
    runs: &[FollowerRun],
) {
    let again: Vec<Option<LeaderRun>> =
        runs.par_iter().map(|r| sc.leader_run_ahead_of(r)).collect();
    for (r, with) in report.modes.iter_mut().zip(&again) {
        if let Some(w) = with {
            r.leader = LeaderGain::new(leader, w);
        }
    }
}

/// `leadpredict compare SCENARIO --out DIR`.
pub fn run(scenario_path: &Path, out: &Path) -> anyhow::Result<CompareReport> {
    let sc = Scenario::load(scenario_path)?;
    for w in sc.warnings().into_iter().chain(sc.training_warning()) {
        eprintln!("warning: {}: {w}", sc.file.display());
    }
    let bar = super::progress_bar("leader", 1000);
    let leader =
        sc.scenario_leader_run_with(|f| bar.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64));
    bar.finish_and_clear();
    let bar = super::progress_bar(
        "followers (constant, predictor, perfect) [m]",
        (3.0 * leader.totals.distance_m) as u64,
    );
    let (mut report, runs) = compare_with_progress(&sc, &leader, &bar)?;
    bar.finish_and_clear();
    add_leader_gains(&sc, &leader, &mut report, &runs);
    ensure_dir(out)?;
    write_json(&out.join("compare.json"), &report)?;
    write_plots(out, &sc, &leader, &report, &runs)?;
    write_timeseries(&out.join("compare_timeseries.csv"), &leader, &report, &runs)?;
    Ok(report)
}

/// One row per second: the leader, and per mode the follower's speed, true gap and what drove it.
fn write_timeseries(
    path: &Path,
    leader: &LeaderRun,
    report: &CompareReport,
    runs: &[FollowerRun],
) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let mut header = vec![
        "t_s".to_string(),
        "leader_s_m".into(),
        "leader_v_mps".into(),
        "grade".into(),
    ];
    for r in &report.modes {
        let m = r.mode.as_str();
        header.extend([
            format!("{m}_v_mps"),
            format!("{m}_gap_m"),
            format!("{m}_traction_kn"),
            format!("{m}_brake_kn"),
            format!("{m}_fuel_g"),
            format!("{m}_driver"),
        ]);
    }
    w.write_record(&header)?;
    let dt = leader.samples.get(1).map(|s| s.t).unwrap_or(1.0);
    let every = ((1.0 / dt).round() as usize).max(1);
    // Fuel used up to each sample, per mode [g]: where along the trip two modes part.
    let fuel_g: Vec<Vec<f64>> = runs
        .iter()
        .map(|run| {
            run.samples
                .iter()
                .scan(0.0, |acc, f| {
                    *acc += f.own.fuel_rate_gps * dt;
                    Some(*acc)
                })
                .collect()
        })
        .collect();
    for (k, lead) in leader.samples.iter().enumerate().step_by(every) {
        let mut row = vec![
            format!("{:.1}", lead.t),
            format!("{:.2}", lead.s),
            format!("{:.3}", lead.v),
            format!("{:.4}", lead.grade),
        ];
        for ((r, run), fuel) in report.modes.iter().zip(runs).zip(&fuel_g) {
            let Some(f) = run.samples.get(k) else {
                row.extend(std::iter::repeat_n(String::new(), 6));
                continue;
            };
            // The control step in force at this sample.
            let i = r.fallback_log.partition_point(|&(t, _)| t <= lead.t + 1e-9);
            let driver = match i.checked_sub(1).and_then(|i| r.fallback_log[i].1) {
                None => "qp".to_string(),
                Some(reason) => serde_json::to_value(reason)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default(),
            };
            row.extend([
                format!("{:.3}", f.own.v),
                format!("{:.2}", f.gap_m),
                format!("{:.2}", f.own.traction_force_n / 1000.0),
                format!(
                    "{:.2}",
                    (f.own.retarder_force_n + f.own.service_brake_force_n) / 1000.0
                ),
                format!("{:.2}", fuel[k]),
                driver,
            ]);
        }
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

fn write_plots(
    out: &Path,
    sc: &Scenario,
    leader: &LeaderRun,
    report: &CompareReport,
    runs: &[FollowerRun],
) -> anyhow::Result<()> {
    let dt = sc.clock.dt;
    let l = PlotColumns::of(leader.samples.iter(), dt);
    let mut speed = vec![Line::of(Role::Leader, &l.s_km, &l.v_kmh)];
    let (mut gaps, mut traction, mut brake) = (Vec::new(), Vec::new(), Vec::new());
    for (r, run) in report.modes.iter().zip(runs) {
        let role = r.mode.role();
        let f = PlotColumns::of(run.samples.iter().map(|x| &x.own), dt);
        let g: Vec<f64> = run.samples.iter().map(|x| x.gap_m).collect();
        speed.push(Line::of(role, &f.s_km, &f.v_kmh));
        gaps.push(Line::of(role, &f.s_km, &g));
        traction.push(Line::windowed(role, &f.traction_kn));
        brake.push(Line::windowed(role, &f.brake_kn));
    }
    let from = runs
        .first()
        .and_then(|r| r.samples.first())
        .map_or(0.0, |x| x.own.s);
    let to = leader.samples.last().map_or(from, |x| x.s);
    let elevation = || elevation_chart(&sc.road, from, to);
    // All modes drive alike until the end of training: one position for all.
    let verticals: Vec<Mark> = runs
        .first()
        .and_then(|r| r.samples.iter().find(|x| x.own.t >= report.train_until_s))
        .filter(|_| report.train_until_s > 0.0)
        .map(|x| {
            Mark::new(
                Role::TrainingEnd,
                format!("end of training ({:.0} s)", report.train_until_s),
                x.own.s / 1000.0,
            )
        })
        .into_iter()
        .collect();
    let title = format!(
        "{} ({} leader)",
        sc.name,
        leader.controller.as_str().to_uppercase()
    );
    let figure = |title: String, charts: Vec<Chart>| Figure {
        title,
        x_label: axis::DISTANCE_KM.to_string(),
        charts,
        verticals: verticals
            .iter()
            .map(|m| Mark {
                label: m.label.clone(),
                style: m.style,
                at: m.at,
            })
            .collect(),
    };
    plot::draw(
        &out.join("compare_speed_gap.svg"),
        &figure(
            title.clone(),
            vec![
                Chart::new(axis::SPEED_KMH, speed),
                Chart::new(axis::GAP_M, gaps).with_levels(gap_levels(sc)),
                elevation(),
            ],
        ),
    )?;
    plot::draw(
        &out.join("compare_forces.svg"),
        &figure(
            format!("{title}: {MEAN}"),
            vec![
                Chart::new("traction force [kN]", traction),
                Chart::new("brake force [kN]", brake),
                elevation(),
            ],
        ),
    )?;
    let bars = |f: &dyn Fn(&ModeResult) -> f64| {
        report
            .modes
            .iter()
            .map(|r| Bar::of(r.mode.role(), f(r)))
            .collect::<Vec<_>>()
    };
    plot::draw_bars(
        &out.join("compare_fuel.svg"),
        &format!(
            "{title}: fuel over the same {:.1} km after training",
            report.modes[0].equal_distance.test_distance_m / 1000.0
        ),
        &[
            BarChart {
                y_label: "fuel after training [L/100 km]".into(),
                bars: bars(&|r| r.equal_distance.test_fuel_l_per_100km),
                decimals: 2,
            },
            BarChart {
                y_label: "fuel saving vs constant speed [%]".into(),
                bars: bars(&|r| 100.0 * r.equal_distance.test_saving_vs_constant),
                decimals: 2,
            },
        ],
    )?;
    Ok(())
}
