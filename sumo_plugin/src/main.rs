//! `leadpredict-sumo run CONFIG --out DIR`: runs a SUMO scenario with leadpredict-driven trucks and
//! writes summary.json, trucks.csv and SUMO's collision output into DIR.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use leadpredict_sumo::config::Config;
use leadpredict_sumo::plugin::{write_outputs, Runner};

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
    },
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Cmd::Run {
            config,
            out,
            end,
            tripinfo,
            trace,
        } => {
            let mut cfg = Config::from_file(&config)?;
            if end.is_some() {
                cfg.end_s = end;
            }
            std::fs::create_dir_all(&out)
                .with_context(|| format!("cannot create output directory {}", out.display()))?;
            let mut runner = Runner::new(cfg);
            let collision_file = out.join("collisions.xml");
            runner.extra_sumo_args = vec![
                "--collision-output".into(),
                collision_file.to_string_lossy().into_owned(),
            ];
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
