//! `leadpredict-sumo run CONFIG --out DIR`: runs a SUMO scenario with leadpredict-driven trucks and
//! writes summary.json, trucks.csv and SUMO's collision output into DIR.
//! `leadpredict-sumo bench --trucks N --hours H`: N controlled trucks among cars on the 108 km
//! long-haul network; prints wall time, real-time factor and where the time went.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use leadpredict_sumo::bench::{self, BenchSpec};
use leadpredict_sumo::config::Config;
use leadpredict_sumo::paired;
use leadpredict_sumo::plugin::{write_outputs, RunSummary, Runner};

#[derive(Parser)]
#[command(
    version,
    about = "Trucks in SUMO driven by leadpredict's truck model and controllers"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario file (TOML).
    Run {
        config: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Stop after this simulated time [s] (overrides the file's end_s).
        #[arg(long)]
        end: Option<f64>,
        /// Also write SUMO's tripinfo output (with HBEFA4 emissions per vehicle).
        #[arg(long)]
        tripinfo: bool,
        /// Write a per-step trace of every controlled truck to DIR/trace.csv.
        #[arg(long)]
        trace: bool,
        /// Seed of SUMO's traffic and of the trucks' sensor noise (overrides the file's `seed`
        /// and the .sumocfg's random seed).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Two scenario files (a baseline and a change, e.g. hilly20_mpc_constant.toml and
    /// hilly20_mpc_predictor.toml) on the same seeds: the MPC followers' fuel saving per seed,
    /// its mean with a 95 % interval, and the cut-ins of each run.
    Paired {
        baseline: PathBuf,
        treatment: PathBuf,
        /// Seeds: a range (1-10) or a list (1,4,9).
        #[arg(long, default_value = "1-10")]
        seeds: String,
        /// Output directory (per seed and arm the run's files; paired.csv, paired.json).
        #[arg(long)]
        out: PathBuf,
        /// Stop every run after this simulated time [s].
        #[arg(long)]
        end: Option<f64>,
    },
    /// Benchmark: N controlled trucks (platoons of 2-4: CC/LACC leaders, predictor + MPC
    /// followers) plus cars on the 108 km long-haul network.
    Bench {
        #[arg(long, default_value_t = 100)]
        trucks: usize,
        /// Simulated time [h].
        #[arg(long, default_value_t = 1.0)]
        hours: f64,
        /// Where the generated routes, sumocfg, scenario and results go (default: a temporary
        /// directory, removed afterwards).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, default_value_t = 900)]
        cars_per_hour: u32,
        /// Uncontrolled SUMO trucks per hour.
        #[arg(long, default_value_t = 90)]
        sumo_trucks_per_hour: u32,
        /// Predictor of the MPC followers.
        #[arg(long, default_value = "auto")]
        predictor: String,
        /// Worker threads for the trucks' controllers (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
        /// SUMO step length and controller period [s].
        #[arg(long, default_value_t = bench::DEFAULT_STEP_LENGTH_S)]
        step_length: f64,
        /// Latency of the MPC followers' QP solves [s]: a plan starts this long after the
        /// measurements it is built from, and the solves run while SUMO steps (default: one
        /// step; 0: every solve within its control step, nothing overlaps).
        #[arg(long)]
        solve_latency: Option<f64>,
        /// Event-triggered re-planning: the MPC followers skip a regular solve while leader,
        /// own speed and gap stay in the plan's tube, at most this long [s] (0: solve every
        /// second; `mpc.replan_max_interval_s`).
        #[arg(long, default_value_t = 0.0)]
        replan_max_interval: f64,
        /// Seed of the trucks' sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn print_bench(s: &RunSummary) {
    let t = &s.timing;
    let followers = s.trucks.iter().filter(|t| t.controller == "mpc").count();
    let ms = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.2} ms"));
    let share = |x: f64| 100.0 * x / s.wall_time_s;
    let other = s.wall_time_s - t.sumo_start_s - t.sumo_step_s - t.sumo_io_s - t.controllers_s;
    println!(
        "{} controlled trucks ({followers} predictor + MPC followers), {:.0} s simulated, {} SUMO steps",
        s.controlled_trucks, s.sim_time_s, s.steps
    );
    println!(
        "wall time {:.1} s, real-time factor {:.1}x, {} worker threads",
        s.wall_time_s, s.real_time_factor, t.threads
    );
    println!(
        "MPC: {} QP solves, wall median {} (p99 {}); CPU of a control step with a solve: median {} (p99 {})",
        t.mpc_solves,
        ms(t.mpc_solve_ms_median),
        ms(t.mpc_solve_ms_p99),
        ms(t.mpc_solve_step_cpu_ms_median),
        ms(t.mpc_solve_step_cpu_ms_p99)
    );
    let mpc: Vec<_> = s.trucks.iter().filter(|t| t.controller == "mpc").collect();
    let mut gaps: Vec<f64> = mpc
        .iter()
        .filter_map(|t| t.min_gap_outside_cut_ins_m)
        .collect();
    gaps.sort_by(f64::total_cmp);
    let fuel_kg: f64 = mpc.iter().map(|t| t.fuel_model_g).sum::<f64>() / 1000.0;
    let below_s: f64 = mpc.iter().map(|t| t.time_below_safe_s).sum();
    let fallback: u32 = mpc.iter().map(|t| t.mpc_fallback_steps).sum();
    let stale: u32 = mpc.iter().map(|t| t.mpc_stale_plans).sum();
    println!(
        "MPC followers: fuel {fuel_kg:.1} kg; smallest gap outside cut-ins {} (median over the \
         followers {}); time below the safe distance {below_s:.1} s in all; {fallback} control \
         steps on the safety law; {stale} stale plans solved again",
        gaps.first().map_or("-".into(), |g| format!("{g:.1} m")),
        gaps.get(gaps.len() / 2)
            .map_or("-".into(), |g| format!("{g:.1} m")),
    );
    println!(
        "time split (wall): SUMO steps {:.1} s ({:.0} %), SUMO reads/writes {:.1} s ({:.0} %), \
         controllers {:.1} s ({:.0} %), start {:.1} s, other {:.1} s",
        t.sumo_step_s,
        share(t.sumo_step_s),
        t.sumo_io_s,
        share(t.sumo_io_s),
        t.controllers_s,
        share(t.controllers_s),
        t.sumo_start_s,
        other
    );
    let cpu_total = t.sumo_step_cpu_s + t.sumo_io_cpu_s + t.controllers_cpu_s;
    let cpu_share = |x: f64| 100.0 * x / cpu_total;
    println!(
        "time split (CPU): SUMO steps {:.1} s ({:.0} %), SUMO reads/writes {:.1} s ({:.0} %), \
         controllers {:.1} s ({:.0} %; {:.0} us per truck step; {:.1} s of it alongside SUMO's steps)",
        t.sumo_step_cpu_s,
        cpu_share(t.sumo_step_cpu_s),
        t.sumo_io_cpu_s,
        cpu_share(t.sumo_io_cpu_s),
        t.controllers_cpu_s,
        cpu_share(t.controllers_cpu_s),
        1e6 * t.controllers_cpu_s / t.truck_steps.max(1) as f64,
        t.overlapped_cpu_s,
    );
    println!(
        "on {} cores of its own (CPU times, perfect balance): {:.1} s wall, {:.1}x real time",
        t.threads,
        t.uncontended_wall_s,
        s.sim_time_s / t.uncontended_wall_s
    );
    println!("collisions: {}", s.collisions.len());
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Cmd::Run {
            config,
            out,
            end,
            tripinfo,
            trace,
            seed,
        } => {
            let mut cfg = Config::from_file(&config)?;
            if end.is_some() {
                cfg.end_s = end;
            }
            if let Some(seed) = seed {
                cfg.seed = seed;
            }
            std::fs::create_dir_all(&out)
                .with_context(|| format!("cannot create output directory {}", out.display()))?;
            let mut runner = Runner::new(cfg);
            let collision_file = out.join("collisions.xml");
            runner.extra_sumo_args = vec![
                "--collision-output".into(),
                collision_file.to_string_lossy().into_owned(),
            ];
            if let Some(seed) = seed {
                runner
                    .extra_sumo_args
                    .extend(["--seed".into(), seed.to_string()]);
            }
            if trace {
                runner.trace = Some(out.join("trace.csv"));
            }
            if tripinfo {
                runner.extra_sumo_args.extend([
                    "--tripinfo-output".into(),
                    out.join("tripinfo.xml").to_string_lossy().into_owned(),
                    "--device.emissions.probability".into(),
                    "1".into(),
                ]);
            }
            let summary = runner.run()?;
            write_outputs(&summary, &out)?;
            println!(
                "{}: {} controlled trucks, {:.0} s simulated in {:.1} s ({:.0}x real time), {} collisions",
                summary.scenario,
                summary.controlled_trucks,
                summary.sim_time_s,
                summary.wall_time_s,
                summary.real_time_factor,
                summary.collisions.len()
            );
            for t in &summary.trucks {
                println!(
                    "  {:8} {:5} fuel {:6.2} l/100km (HBEFA4 {:6.2})  min gap {:>6}  brake {:7.0} kJ  overrides {}",
                    t.id,
                    t.controller,
                    t.fuel_model_l_per_100km,
                    t.fuel_sumo_l_per_100km,
                    t.min_gap_m.map_or("-".into(), |g| format!("{g:.1}")),
                    t.brake_energy_kj,
                    t.sumo_speed_overrides
                );
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        Cmd::Paired {
            baseline,
            treatment,
            seeds,
            out,
            end,
        } => {
            let seeds = paired::parse_seeds(&seeds)?;
            for f in [&baseline, &treatment] {
                Config::from_file(f)?;
            }
            let study = paired::run(&baseline, &treatment, &seeds, &out, end)?;
            paired::print(&study);
            println!("wrote {}", out.display());
            Ok(())
        }
        Cmd::Bench {
            trucks,
            hours,
            out,
            cars_per_hour,
            sumo_trucks_per_hour,
            predictor,
            threads,
            step_length,
            solve_latency,
            replan_max_interval,
            seed,
        } => {
            if let Some(n) = threads {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .context("cannot set up the worker threads")?;
            }
            let spec = BenchSpec {
                cars_per_hour,
                sumo_trucks_per_hour,
                predictor,
                step_length_s: step_length,
                solve_latency_s: solve_latency,
                replan_max_interval_s: replan_max_interval,
                seed,
                ..BenchSpec::new(trucks, hours)
            };
            let temp = match out {
                Some(_) => None,
                None => Some(tempfile::tempdir().context("cannot create a temporary directory")?),
            };
            let dir = out.unwrap_or_else(|| temp.as_ref().expect("made above").path().into());
            let summary = bench::run(&spec, &dir)?;
            write_outputs(&summary, &dir)?;
            print_bench(&summary);
            if temp.is_none() {
                println!("wrote {}", dir.display());
            }
            anyhow::ensure!(
                summary.collisions.is_empty(),
                "SUMO reported collisions: {:?}",
                summary.collisions
            );
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
