//! The `sweep` command: the two hypotheses the thesis leaves open at the end of section 5.3.9 —
//! that prediction matters more at short gaps and for a follower much heavier than its leader.
//! Desired gap x follower mass behind a 40 t leader, CC and LACC leaders; for each cell the fuel
//! savings of the predictor and of perfect information against the constant-speed assumption,
//! with the follower's gap-dependent drag on and off (`[sim] drafting`), down to the short gaps
//! where drafting pays. The safe gap stays the scenario's fraction of the desired gap. Each cell
//! can be run over several radar-noise seeds (`--seeds`): the row holds the means and the sample
//! standard deviations, `sweep_seeds.csv` every run.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::compare::{compare, CompareReport, Mode};
use crate::control::ControllerKind;
use crate::grid::{Axis, Cell, Grid, RunKind};
use crate::report::plot::{draw_grid, Chart, Grid as Panels, Line, Mark, SharedY};
use crate::report::style::Role;
use crate::report::{ensure_dir, write_csv};
use crate::scenario::Scenario;

#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Scenario with the CC leader (its predictor is used for the CC cells); default: the bundled one.
    #[arg(long, default_value_os_t = crate::scenario::bundled("scenarios/long_haul_cc.toml"))]
    pub cc: PathBuf,
    /// Scenario with the LACC leader; default: the bundled one.
    #[arg(long, default_value_os_t = crate::scenario::bundled("scenarios/long_haul_lacc.toml"))]
    pub lacc: PathBuf,
    /// Desired gaps [m].
    #[arg(long, value_delimiter = ',', default_value = "6,9,12,18,24,36,48")]
    pub gaps: Vec<f64>,
    /// Follower masses [t].
    #[arg(long, value_delimiter = ',', default_value = "40")]
    pub masses_t: Vec<f64>,
    /// Drafting settings to run every cell with (`true`: gap-dependent drag).
    #[arg(long, value_delimiter = ',', default_value = "true,false")]
    pub drafting: Vec<bool>,
    /// Only drive the first part of the road [km] (default: all of it).
    #[arg(long)]
    pub distance_km: Option<f64>,
    /// Sensor seeds per cell: the scenario's `[sim] seed` and the next ones (1: the scenario's).
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
}

/// One cell of the sweep: means over its seeds (one run: that run), `*_std` the sample standard
/// deviations over the seeds (0 with one seed), min gap and collisions over all of them.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub leader: ControllerKind,
    pub desired_gap_m: f64,
    pub follower_mass_t: f64,
    pub drafting: bool,
    /// Number of seeds behind the means (in `sweep_seeds.csv`: the run's seed).
    pub seeds: u64,
    pub fuel_constant_kg: f64,
    pub fuel_predictor_kg: f64,
    pub fuel_perfect_kg: f64,
    pub saving_predictor: f64,
    pub saving_perfect: f64,
    pub savings_fraction_of_perfect: f64,
    pub brake_constant_mj: f64,
    pub brake_predictor_mj: f64,
    pub brake_perfect_mj: f64,
    pub min_gap_m: f64,
    pub collisions: usize,
    pub fuel_constant_std_kg: f64,
    pub fuel_predictor_std_kg: f64,
    pub fuel_perfect_std_kg: f64,
    pub saving_predictor_std: f64,
    pub saving_perfect_std: f64,
}

impl SweepRow {
    /// The row of one compare run of `sc` (its `seeds` field holds the run's seed).
    pub fn of(sc: &Scenario, report: &CompareReport) -> SweepRow {
        let m = |mode| report.mode(mode);
        SweepRow {
            leader: report.leader_controller,
            desired_gap_m: sc.raw.follower.desired_gap_m,
            follower_mass_t: sc.follower_params.mass_kg / 1000.0,
            drafting: sc.raw.sim.drafting,
            seeds: sc.raw.sim.seed,
            fuel_constant_kg: m(Mode::Constant).fuel_kg,
            fuel_predictor_kg: m(Mode::Predictor).fuel_kg,
            fuel_perfect_kg: m(Mode::Perfect).fuel_kg,
            saving_predictor: m(Mode::Predictor).fuel_saving_vs_constant,
            saving_perfect: m(Mode::Perfect).fuel_saving_vs_constant,
            savings_fraction_of_perfect: report.savings_fraction_of_perfect,
            brake_constant_mj: m(Mode::Constant).brake_energy_j / 1e6,
            brake_predictor_mj: m(Mode::Predictor).brake_energy_j / 1e6,
            brake_perfect_mj: m(Mode::Perfect).brake_energy_j / 1e6,
            min_gap_m: report
                .modes
                .iter()
                .map(|r| r.min_gap_m)
                .fold(f64::INFINITY, f64::min),
            collisions: report.modes.iter().map(|r| r.collisions).sum(),
            fuel_constant_std_kg: 0.0,
            fuel_predictor_std_kg: 0.0,
            fuel_perfect_std_kg: 0.0,
            saving_predictor_std: 0.0,
            saving_perfect_std: 0.0,
        }
    }
}

/// One cell of a plan (`src/grid.rs`): `compare` on the cell's scenario, as a sweep row.
pub fn run_cell(cell: &Cell) -> anyhow::Result<SweepRow> {
    let sc = cell.scenario()?;
    let leader = sc.scenario_leader_run();
    let (report, _) = compare(&sc, &leader)?;
    Ok(SweepRow::of(&sc, &report))
}

/// The sweep's grid as a plan (`src/grid.rs`): both scenarios x desired gap (also the initial
/// gap) x follower mass x drafting, the road cut at `--distance-km`, on the scenarios' own seed.
/// The plan file `scenarios/studies/sweep.toml` is this grid for the default arguments, and
/// `run` drives exactly these cells (`--seeds N` runs each also on the next N - 1 seeds).
pub fn grid(args: &SweepArgs) -> anyhow::Result<Grid> {
    for (name, v) in [("--gaps", &args.gaps), ("--masses-t", &args.masses_t)] {
        anyhow::ensure!(
            v.iter().all(|x| x.is_finite() && *x > 0.0),
            "{name}: all values must be positive"
        );
    }
    anyhow::ensure!(
        !args.drafting.is_empty(),
        "--drafting: give true, false or both"
    );
    let mut set = toml::Table::new();
    if let Some(km) = args.distance_km {
        anyhow::ensure!(km > 0.0, "--distance-km must be positive, got {km}");
        // At most the road ahead of every scenario's leader.
        let mut distance_m = km * 1000.0;
        for path in [&args.cc, &args.lacc] {
            distance_m = distance_m.min(Scenario::load(path)?.clock.distance_m);
        }
        set.insert("sim.distance_m".into(), distance_m.into());
    }
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    // One seed: each scenario's own. More: the CC scenario's seed and the next ones, for both.
    let seeds = if args.seeds > 1 {
        let first = Scenario::load(&args.cc)?.raw.sim.seed;
        (first..first + args.seeds).collect()
    } else {
        Vec::new()
    };
    let floats = |v: &[f64], scale: f64| v.iter().map(|&x| (x * scale).into()).collect();
    Ok(Grid {
        run: RunKind::Compare,
        scenarios: vec![args.cc.clone(), args.lacc.clone()],
        seeds,
        out: None,
        set,
        axes: vec![
            Axis {
                keys: vec![
                    "follower.desired_gap_m".into(),
                    "follower.initial_gap_m".into(),
                ],
                values: floats(&args.gaps, 1.0),
            },
            Axis {
                keys: vec!["follower.mass_kg".into()],
                values: floats(&args.masses_t, 1000.0),
            },
            Axis {
                keys: vec!["sim.drafting".into()],
                values: args.drafting.iter().map(|&d| d.into()).collect(),
            },
        ],
    })
}

/// Mean and sample standard deviation (0 for a single value).
fn mean_std(x: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = x.clone().count() as f64;
    let mean = x.clone().sum::<f64>() / n;
    let var = if n > 1.0 {
        x.map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// The row of one cell from its runs over the seeds.
fn aggregate(runs: &[SweepRow]) -> SweepRow {
    let first = &runs[0];
    let stat = |f: fn(&SweepRow) -> f64| mean_std(runs.iter().map(f));
    let (fuel_constant_kg, fuel_constant_std_kg) = stat(|r| r.fuel_constant_kg);
    let (fuel_predictor_kg, fuel_predictor_std_kg) = stat(|r| r.fuel_predictor_kg);
    let (fuel_perfect_kg, fuel_perfect_std_kg) = stat(|r| r.fuel_perfect_kg);
    let (saving_predictor, saving_predictor_std) = stat(|r| r.saving_predictor);
    let (saving_perfect, saving_perfect_std) = stat(|r| r.saving_perfect);
    SweepRow {
        seeds: runs.len() as u64,
        fuel_constant_kg,
        fuel_predictor_kg,
        fuel_perfect_kg,
        saving_predictor,
        saving_perfect,
        savings_fraction_of_perfect: stat(|r| r.savings_fraction_of_perfect).0,
        brake_constant_mj: stat(|r| r.brake_constant_mj).0,
        brake_predictor_mj: stat(|r| r.brake_predictor_mj).0,
        brake_perfect_mj: stat(|r| r.brake_perfect_mj).0,
        min_gap_m: runs
            .iter()
            .map(|r| r.min_gap_m)
            .fold(f64::INFINITY, f64::min),
        collisions: runs.iter().map(|r| r.collisions).sum(),
        fuel_constant_std_kg,
        fuel_predictor_std_kg,
        fuel_perfect_std_kg,
        saving_predictor_std,
        saving_perfect_std,
        ..first.clone()
    }
}

/// Runs the sweep on all cores and writes `sweep.csv`, `sweep_seeds.csv`, `sweep.svg` and
/// `sweep_fuel.svg` into `args.out`.
pub fn run(args: &SweepArgs) -> anyhow::Result<Vec<SweepRow>> {
    let grid = grid(args)?;
    for path in &grid.scenarios {
        let base = Cell {
            id: path.display().to_string(),
            scenario: path.clone(),
            overrides: grid
                .set
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
        };
        let sc = base.scenario()?;
        // The same warnings as `compare`: e.g. a distance that fits inside the training period
        // leaves every cell at 0 % (the modes drive alike throughout).
        for w in sc.warnings().into_iter().chain(sc.training_warning()) {
            eprintln!("warning: {}: {w}", sc.file.display());
        }
    }
    // The seeds are the grid's last axis, so the runs of one cell are adjacent.
    let runs_per_cell = grid.seeds.len().max(1);
    let cells = grid.cells();
    let bar = super::progress_bar("sweep", cells.len() as u64);
    let runs: Vec<SweepRow> = cells
        .par_iter()
        .map(|c| {
            let r = run_cell(c);
            bar.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    bar.finish_and_clear();
    let rows: Vec<SweepRow> = runs.chunks(runs_per_cell).map(aggregate).collect();
    ensure_dir(&args.out)?;
    write_csv(&args.out.join("sweep.csv"), &rows)?;
    write_csv(&args.out.join("sweep_seeds.csv"), &runs)?;
    plot(&args.out, &rows)?;
    Ok(rows)
}

/// Small multiples, one panel per leader x follower mass (rows) x drafting (columns), the
/// desired gap on x and one line per mode in its style of every other figure: `sweep.svg` the
/// fuel saving against constant-speed prediction (one y scale for all panels), `sweep_fuel.svg`
/// the follower fuel (one y scale per row: a heavier follower burns more).
pub fn plot(dir: &Path, rows: &[SweepRow]) -> anyhow::Result<()> {
    let mut masses: Vec<f64> = rows.iter().map(|r| r.follower_mass_t).collect();
    masses.sort_by(f64::total_cmp);
    masses.dedup();
    let mut draftings: Vec<bool> = rows.iter().map(|r| r.drafting).collect();
    draftings.sort_by_key(|d| !d);
    draftings.dedup();
    let mut saving = Vec::new();
    let mut fuel = Vec::new();
    let mut titles = Vec::new();
    for kind in [ControllerKind::Cc, ControllerKind::Lacc] {
        for &mass in &masses {
            for &drafting in &draftings {
                let mut cells: Vec<&SweepRow> = rows
                    .iter()
                    .filter(|r| r.leader == kind && r.follower_mass_t == mass)
                    .filter(|r| r.drafting == drafting)
                    .collect();
                if cells.is_empty() {
                    continue;
                }
                cells.sort_by(|a, b| a.desired_gap_m.total_cmp(&b.desired_gap_m));
                let gaps: Vec<f64> = cells.iter().map(|r| r.desired_gap_m).collect();
                let of = |f: fn(&SweepRow) -> f64| cells.iter().map(|r| f(r)).collect::<Vec<_>>();
                saving.push(
                    Chart::new(
                        "fuel saving vs constant [%]",
                        vec![
                            Line::of(Role::Predictor, &gaps, &of(|r| 100.0 * r.saving_predictor)),
                            Line::of(Role::Perfect, &gaps, &of(|r| 100.0 * r.saving_perfect)),
                        ],
                    )
                    .with_levels(vec![Mark::new(
                        Role::Constant,
                        "follower, constant-speed prediction (0 %)",
                        0.0,
                    )]),
                );
                fuel.push(Chart::new(
                    "follower fuel [kg]",
                    vec![
                        Line::of(Role::Constant, &gaps, &of(|r| r.fuel_constant_kg)),
                        Line::of(Role::Predictor, &gaps, &of(|r| r.fuel_predictor_kg)),
                        Line::of(Role::Perfect, &gaps, &of(|r| r.fuel_perfect_kg)),
                    ],
                ));
                titles.push(format!(
                    "{} leader, {mass:.0} t follower, drafting {}",
                    kind.as_str().to_uppercase(),
                    if drafting { "on" } else { "off" }
                ));
            }
        }
    }
    let grid = |title: &str, panels, shared_y| Panels {
        title: title.to_string(),
        x_label: "desired gap [m]".to_string(),
        columns: draftings.len(),
        shared_y,
        panels,
        titles: titles.clone(),
    };
    draw_grid(
        &dir.join("sweep.svg"),
        &grid(
            "Fuel saving against constant-speed prediction by desired gap (40 t leader)",
            saving,
            SharedY::All,
        ),
    )?;
    draw_grid(
        &dir.join("sweep_fuel.svg"),
        &grid(
            "Follower fuel by desired gap (40 t leader)",
            fuel,
            SharedY::Row,
        ),
    )
}

/// The table: fuel means [kg] and the savings vs constant as mean +- sample std over the seeds [%].
pub fn print(rows: &[SweepRow]) {
    println!(
        "{:<6} {:>7} {:>7} {:>5} {:>5} {:>10} {:>10} {:>10} {:>14} {:>14} {:>7}",
        "leader",
        "gap m",
        "mass t",
        "draft",
        "seeds",
        "const kg",
        "pred kg",
        "perf kg",
        "pred % (sd)",
        "perf % (sd)",
        "coll"
    );
    for r in rows {
        let pct = |m: f64, sd: f64| format!("{:.2} ({:.2})", 100.0 * m, 100.0 * sd);
        println!(
            "{:<6} {:>7.0} {:>7.0} {:>5} {:>5} {:>10.3} {:>10.3} {:>10.3} {:>14} {:>14} {:>7}",
            r.leader.as_str(),
            r.desired_gap_m,
            r.follower_mass_t,
            if r.drafting { "on" } else { "off" },
            r.seeds,
            r.fuel_constant_kg,
            r.fuel_predictor_kg,
            r.fuel_perfect_kg,
            pct(r.saving_predictor, r.saving_predictor_std),
            pct(r.saving_perfect, r.saving_perfect_std),
            r.collisions
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seed: u64, fuel_constant_kg: f64, saving_predictor: f64, min_gap_m: f64) -> SweepRow {
        SweepRow {
            leader: ControllerKind::Cc,
            desired_gap_m: 24.0,
            follower_mass_t: 40.0,
            drafting: true,
            seeds: seed,
            fuel_constant_kg,
            fuel_predictor_kg: 0.0,
            fuel_perfect_kg: 0.0,
            saving_predictor,
            saving_perfect: 0.0,
            savings_fraction_of_perfect: 0.0,
            brake_constant_mj: 0.0,
            brake_predictor_mj: 0.0,
            brake_perfect_mj: 0.0,
            min_gap_m,
            collisions: 1,
            fuel_constant_std_kg: 0.0,
            fuel_predictor_std_kg: 0.0,
            fuel_perfect_std_kg: 0.0,
            saving_predictor_std: 0.0,
            saving_perfect_std: 0.0,
        }
    }

    /// A cell's row: means, sample standard deviations (n - 1: three seeds are a small sample),
    /// the smallest gap and all collisions over its runs; one run is its own row.
    #[test]
    fn a_cell_row_is_the_mean_and_sample_spread_of_its_seeds() {
        let runs = [
            run(1, 28.0, 0.01, 12.0),
            run(2, 29.0, 0.02, 11.0),
            run(3, 30.0, 0.03, 13.0),
        ];
        let row = aggregate(&runs);
        assert_eq!(row.seeds, 3);
        assert!((row.fuel_constant_kg - 29.0).abs() < 1e-12);
        assert!((row.fuel_constant_std_kg - 1.0).abs() < 1e-12);
        assert!((row.saving_predictor - 0.02).abs() < 1e-12);
        assert!((row.saving_predictor_std - 0.01).abs() < 1e-12);
        assert_eq!(row.min_gap_m, 11.0);
        assert_eq!(row.collisions, 3);
        let one = aggregate(&runs[..1]);
        assert_eq!((one.seeds, one.fuel_constant_std_kg), (1, 0.0));
        assert_eq!(one.fuel_constant_kg, 28.0);
    }
}
