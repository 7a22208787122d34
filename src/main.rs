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
    /// Run the MPC follower with constant-speed, predictor and perfect-information leader futures
    /// behind the same leader (Table 5.3); write compare.json and plots.
    Compare {
        /// Scenario TOML file.
        scenario: PathBuf,
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// Desired gap x follower mass sweep, CC and LACC leaders: sweep.csv and sweep.svg.
    Sweep(leadpredict::cmd::sweep::SweepArgs),
    /// Seeded Monte Carlo campaign of hostile runs: stress.csv, summary.json, stress.svg.
    Stress(leadpredict::cmd::stress::StressArgs),
    /// Write the leader zoo: >= 40 leader logs of other designs over four roads, split into
    /// tune and holdout (zoo.csv).
    Zoo(leadpredict::cmd::zoo::ZooArgs),
    /// Evaluate a predictor on a leader log (thesis mode and horizon mode).
    Evaluate(leadpredict::evaluate::EvaluateArgs),
    /// Identification studies of chapters 3 and 4.
    #[command(subcommand)]
    Study(Study),
}

#[derive(Subcommand)]
enum Study {
    /// Grey-box parameter estimation, the four cases of section 3.4.
    Greybox(leadpredict::study::GreyboxArgs),
    /// ARX against the switched predictors, NRMSE (4.7).
    Blackbox(leadpredict::study::BlackboxArgs),
    /// Every predictor on the leader set (other masses, set speeds, drivelines, roads): the
    /// held-out figures of issue 11.
    Generalization(leadpredict::generalization::GeneralizationArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or(Command::Compare {
        scenario: leadpredict::scenario::bundled("scenarios/long_haul_lacc.toml"),
        out: PathBuf::from("out"),
    });
    let result =
        match command {
            Command::Simulate { scenario, out } => leadpredict::cmd::simulate::run(&scenario, &out)
                .map(|s| {
                    print_simulate(&s);
                    println!("wrote {}", out.display());
                }),
            Command::Compare { scenario, out } => leadpredict::cmd::compare::run(&scenario, &out)
                .map(|r| {
                    r.print();
                    println!("wrote {}", out.display());
                }),
            Command::Sweep(args) => leadpredict::cmd::sweep::run(&args).map(|rows| {
                leadpredict::cmd::sweep::print(&rows);
                println!("wrote {}", args.out.display());
            }),
            Command::Stress(args) => {
                leadpredict::cmd::stress::run(&args).map(|o| leadpredict::cmd::stress::print(&o))
            }
            Command::Zoo(args) => leadpredict::cmd::zoo::run(&args).map(|entries| {
                let holdout = entries.iter().filter(|e| e.split == "holdout").count();
                println!(
                    "{} leader logs ({holdout} holdout), index {}",
                    entries.len(),
                    args.out.join("zoo.csv").display()
                );
            }),
            Command::Evaluate(args) => leadpredict::evaluate::run(&args).map(|r| println!("{r}")),
            Command::Study(Study::Greybox(args)) => leadpredict::study::greybox(&args).map(|r| {
                println!("{r}");
                println!("wrote {}", args.out.display());
            }),
            Command::Study(Study::Blackbox(args)) => leadpredict::study::blackbox(&args).map(|r| {
                println!("{r}");
                println!("wrote {}", args.out.display());
            }),
            Command::Study(Study::Generalization(args)) => leadpredict::generalization::run(&args)
                .map(|r| {
                    println!("{r}");
                    println!("wrote {}", args.out.display());
                }),
        };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn print_simulate(s: &leadpredict::cmd::simulate::Summary) {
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
    if let Some(g) = &s.leader_drafting {
        println!(
            "  leader drafting: {:.3} kg alone, {:.3} kg with the follower behind ({:.2} % less; \
             its trajectory moved by at most {:.2} m, {:.3} m/s)",
            g.fuel_alone_kg,
            g.fuel_with_follower_kg,
            100.0 * g.fuel_saving,
            g.max_position_shift_m,
            g.max_speed_shift_mps
        );
    }
    s.leader_controllers.print();
}
