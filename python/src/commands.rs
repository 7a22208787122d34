//! The commands for Python: `simulate`, `compare`, `evaluate` and `sweep` return what their
//! JSON/CSV files hold (and write the files when given `out`), and the study grid's cells
//! (`plan_cells`, `run_cell`) that `python -m leadpredict.study` runs as Ray tasks.

use std::path::PathBuf;

use leadpredict::cmd::{compare as compare_cmd, simulate as simulate_cmd, sweep as sweep_cmd};
use leadpredict::evaluate::{self as evaluate_cmd, EvaluateArgs};
use leadpredict::grid::{Cell, Grid, RunKind};
use leadpredict::scenario::Scenario;
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::convert::to_py;
use crate::py_err;

fn load(scenario: &PathBuf) -> anyhow::Result<Scenario> {
    let sc = Scenario::load(scenario)?;
    for w in sc.warnings() {
        eprintln!("warning: {}: {w}", sc.file.display());
    }
    Ok(sc)
}

/// `leadpredict simulate`: the content of `summary.json`; with `out` also every file.
#[pyfunction]
#[pyo3(signature = (scenario, out = None))]
fn simulate<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let summary = py
        .detach(|| match &out {
            Some(out) => simulate_cmd::run(&scenario, out),
            None => {
                let sc = load(&scenario)?;
                simulate_cmd::summarize(&sc, indicatif::ProgressBar::hidden()).map(|r| r.0)
            }
        })
        .map_err(py_err)?;
    to_py(py, &summary)
}

fn compare_report(scenario: &PathBuf) -> anyhow::Result<compare_cmd::CompareReport> {
    let sc = load(scenario)?;
    if let Some(w) = sc.training_warning() {
        eprintln!("warning: {}: {w}", sc.file.display());
    }
    let leader = sc.scenario_leader_run();
    let (mut report, runs) = compare_cmd::compare(&sc, &leader)?;
    // As the CLI: each mode's leader fuel with that mode's follower behind it.
    compare_cmd::add_leader_gains(&sc, &leader, &mut report, &runs);
    Ok(report)
}

/// `leadpredict compare`: the content of `compare.json`; with `out` also every file.
#[pyfunction]
#[pyo3(signature = (scenario, out = None))]
fn compare<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let report = py
        .detach(|| match &out {
            Some(out) => compare_cmd::run(&scenario, out),
            None => compare_report(&scenario),
        })
        .map_err(py_err)?;
    to_py(py, &report)
}

/// `leadpredict evaluate`: the content of `evaluation.json`; with `out` also the plot.
#[pyfunction]
#[pyo3(signature = (log, road, predictor, train_until = 1200.0, horizon = 150.0, out = None))]
fn evaluate<'py>(
    py: Python<'py>,
    log: PathBuf,
    road: PathBuf,
    predictor: String,
    train_until: f64,
    horizon: f64,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let args = EvaluateArgs {
        log,
        road,
        predictor,
        train_until,
        out: out.clone().unwrap_or_default(),
        horizon,
    };
    let report = py
        .detach(|| match out {
            Some(_) => evaluate_cmd::run(&args),
            None => evaluate_cmd::score(&args).map(|r| r.0),
        })
        .map_err(py_err)?;
    to_py(py, &report)
}

/// The sweep's arguments as the CLI parses them (one place for `sweep` and `sweep_plan`).
#[allow(clippy::too_many_arguments)]
fn sweep_args(
    gaps: Vec<f64>,
    masses_t: Vec<f64>,
    drafting: Vec<bool>,
    distance_km: Option<f64>,
    out: Option<PathBuf>,
    seeds: u64,
    cc: PathBuf,
    lacc: PathBuf,
) -> sweep_cmd::SweepArgs {
    sweep_cmd::SweepArgs {
        seeds,
        cc,
        lacc,
        gaps,
        masses_t,
        drafting,
        distance_km,
        out: out.unwrap_or_default(),
    }
}

/// `leadpredict sweep`: the rows of `sweep.csv` as dicts (means over the seeds); with `out` also
/// the files. Without `out`, one row per run (cell and seed).
#[pyfunction]
#[pyo3(signature = (gaps = vec![6.0, 9.0, 12.0, 18.0, 24.0, 36.0, 48.0], masses_t = vec![40.0],
                    drafting = vec![true, false], distance_km = None, out = None, seeds = 1,
                    cc = PathBuf::from("scenarios/long_haul_cc.toml"),
                    lacc = PathBuf::from("scenarios/long_haul_lacc.toml")))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    gaps: Vec<f64>,
    masses_t: Vec<f64>,
    drafting: Vec<bool>,
    distance_km: Option<f64>,
    out: Option<PathBuf>,
    seeds: u64,
    cc: PathBuf,
    lacc: PathBuf,
) -> PyResult<Bound<'py, PyAny>> {
    let write = out.is_some();
    let args = sweep_args(gaps, masses_t, drafting, distance_km, out, seeds, cc, lacc);
    let rows = py
        .detach(|| match write {
            true => sweep_cmd::run(&args),
            false => sweep_cmd::grid(&args)?
                .cells()
                .par_iter()
                .map(sweep_cmd::run_cell)
                .collect::<anyhow::Result<Vec<_>>>(),
        })
        .map_err(py_err)?;
    to_py(py, &rows)
}

/// The grid `leadpredict sweep` runs for these arguments, as the text of a plan file for
/// `python -m leadpredict.study` (scenario paths absolute, so it may be written anywhere): the
/// same cells, from the same function.
#[pyfunction]
#[pyo3(signature = (gaps = vec![6.0, 9.0, 12.0, 18.0, 24.0, 36.0, 48.0], masses_t = vec![40.0],
                    drafting = vec![true, false], distance_km = None, seeds = 1,
                    cc = PathBuf::from("scenarios/long_haul_cc.toml"),
                    lacc = PathBuf::from("scenarios/long_haul_lacc.toml")))]
#[allow(clippy::too_many_arguments)]
fn sweep_plan(
    gaps: Vec<f64>,
    masses_t: Vec<f64>,
    drafting: Vec<bool>,
    distance_km: Option<f64>,
    seeds: u64,
    cc: PathBuf,
    lacc: PathBuf,
) -> PyResult<String> {
    let args = sweep_args(gaps, masses_t, drafting, distance_km, None, seeds, cc, lacc);
    (|| {
        let mut grid = sweep_cmd::grid(&args)?;
        for s in &mut grid.scenarios {
            *s = std::path::absolute(&*s)?;
        }
        anyhow::Ok(toml::to_string(&grid)?)
    })()
    .map_err(py_err)
}

/// The grid of a plan file: its run kind, output path and cells (`id`, `scenario`,
/// `overrides`), in the order `leadpredict sweep` runs the same grid.
#[pyfunction]
fn plan_cells<'py>(py: Python<'py>, plan: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let grid = Grid::load(&plan).map_err(py_err)?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("run", to_py(py, &grid.run)?)?;
    d.set_item("out", grid.out.as_ref().map(|p| p.display().to_string()))?;
    let cells = grid.cells();
    d.set_item("cells", to_py(py, &cells)?)?;
    Ok(d.into_any())
}

/// What one cell's run gives, as its JSON text (fields in the CLI's order).
fn cell_result(grid: &Grid, cell: &Cell) -> anyhow::Result<String> {
    Ok(match grid.run {
        RunKind::Compare => serde_json::to_string(&sweep_cmd::run_cell(cell)?)?,
        RunKind::Simulate => {
            let sc = cell.scenario()?;
            let (summary, _, _) = simulate_cmd::summarize(&sc, indicatif::ProgressBar::hidden())?;
            serde_json::to_string(&summary)?
        }
        RunKind::Sumo => anyhow::bail!(
            "cell `{}`: run = \"sumo\" cells run in a leadpredict-sumo process \
             (leadpredict.study.run_sumo_cell), not in this one",
            cell.id
        ),
    })
}

/// Runs cell `index` of the plan file in this process: for `run = "compare"` the row of
/// `leadpredict sweep` (the same columns), for `simulate` the content of `summary.json`;
/// both after the cell's `cell` id and `scenario`.
#[pyfunction]
fn run_cell<'py>(py: Python<'py>, plan: PathBuf, index: usize) -> PyResult<Bound<'py, PyAny>> {
    let (id, scenario, result) = py
        .detach(|| {
            let grid = Grid::load(&plan)?;
            let cells = grid.cells();
            let cell = cells.get(index).ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: no cell {index}: the plan has {} cells",
                    plan.display(),
                    cells.len()
                )
            })?;
            anyhow::Ok((
                cell.id.clone(),
                cell.scenario.display().to_string(),
                cell_result(&grid, cell)?,
            ))
        })
        .map_err(py_err)?;
    let row = pyo3::types::PyDict::new(py);
    row.set_item("cell", id)?;
    row.set_item("scenario", scenario)?;
    let fields = py.import("json")?.call_method1("loads", (result,))?;
    row.call_method1("update", (fields,))?;
    Ok(row.into_any())
}

/// Cell `index` of a `run = "sumo"` plan as the `leadpredict-sumo` scenario file it runs:
/// `cell`, `scenario` (the base file), `toml` (its text with the cell's keys set and `sumocfg`
/// made absolute, so the file may be written anywhere) and `seed` (the top-level `seed` the
/// cell sets, for `leadpredict-sumo run --seed`; None: the file's and the .sumocfg's seeds).
#[pyfunction]
fn sumo_cell<'py>(py: Python<'py>, plan: PathBuf, index: usize) -> PyResult<Bound<'py, PyAny>> {
    let (id, scenario, text, seed) = (|| {
        let grid = Grid::load(&plan)?;
        anyhow::ensure!(
            grid.run == RunKind::Sumo,
            "{}: run = {:?}, not \"sumo\"",
            plan.display(),
            grid.run
        );
        let cells = grid.cells();
        let cell = cells.get(index).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no cell {index}: the plan has {} cells",
                plan.display(),
                cells.len()
            )
        })?;
        let mut table = cell.table()?;
        let at =
            |msg: &str| anyhow::anyhow!("{}: cell `{}`: {msg}", cell.scenario.display(), cell.id);
        let sumocfg = table
            .get("sumocfg")
            .and_then(|v| v.as_str())
            .ok_or_else(|| at("no `sumocfg` (not a leadpredict-sumo scenario file)"))?;
        let base = cell.scenario.parent().unwrap_or(std::path::Path::new("."));
        let sumocfg = std::path::absolute(base.join(sumocfg))?;
        table.insert(
            "sumocfg".into(),
            toml::Value::String(sumocfg.display().to_string()),
        );
        // Only a seed the cell sets: the file's own stays the sensor seed, beside the .sumocfg's.
        let seed = match cell.overrides.iter().rev().find(|(k, _)| k == "seed") {
            None => None,
            Some((_, v)) => Some(
                v.as_integer()
                    .and_then(|s| u64::try_from(s).ok())
                    .ok_or_else(|| at(&format!("seed = {v}: expected a whole number >= 0")))?,
            ),
        };
        anyhow::Ok((
            cell.id.clone(),
            cell.scenario.display().to_string(),
            toml::to_string(&table)?,
            seed,
        ))
    })()
    .map_err(py_err)?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("cell", id)?;
    d.set_item("scenario", scenario)?;
    d.set_item("toml", text)?;
    d.set_item("seed", seed)?;
    Ok(d.into_any())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(plan_cells, m)?)?;
    m.add_function(wrap_pyfunction!(run_cell, m)?)?;
    m.add_function(wrap_pyfunction!(sumo_cell, m)?)?;
    Ok(())
}
