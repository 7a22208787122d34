//! The `leadpredict` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "leadpredict",
    version,
    about = "Preceding-truck speed prediction and a fuel-saving MPC follower"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario (leader + follower); write timeseries.csv, leader_log.csv, summary.json and plots.
    Simulate {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or(Command::Simulate {
        scenario: PathBuf::from("scenarios/long_haul_lacc.toml"),
        out: PathBuf::from("out"),
    });
    let result = match command {
        Command::Simulate { scenario, out } => {
            leadpredict::simulate::run(&scenario, &out).map(|s| {
                print_simulate(&s);
                println!("wrote {}", out.display());
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn print_simulate(s: &leadpredict::simulate::Summary) {
    println!(
        "{}: {:.1} km in {:.0} s",
        s.scenario,
        s.distance_m / 1000.0,
        s.duration_s
    );
    for (who, v) in [("leader", &s.leader), ("follower", &s.follower)] {
        print!(
            "  {who:<8} {:<9} {:>8.3} kg fuel  {:>8.2} MJ engine  {:>7.2} MJ brakes  {:>6.2} km/h",
            v.controller,
            v.fuel_kg,
            v.engine_work_j / 1e6,
            v.brake_energy_j / 1e6,
            v.mean_speed_mps * 3.6
        );
        if let Some(g) = v.min_gap_m {
            print!("  min gap {g:.1} m");
        }
        println!();
    }
    s.leader_controllers.print();
}
