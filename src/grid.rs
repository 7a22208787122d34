//! Study grids: base scenario files x axes of scenario keys x values, expanded into cells, each
//! one scenario with its keys overridden. `leadpredict sweep` builds its grid here and the
//! Python study runner (`python -m leadpredict.study plan.toml`) reads the same grid from a
//! plan file, so a cell of either is the same run.
//!
//! A plan file (relative paths against the plan's directory):
//!
//! ```toml
//! run = "compare"            # or "simulate", or "sumo" (leadpredict-sumo scenario files)
//! scenarios = ["../long_haul_cc.toml", "../long_haul_lacc.toml"]
//! seeds = [1, 2]             # optional: an axis on `sim.seed` (`seed` for "sumo")
//! out = "results.csv"        # optional: where the study writes its rows (.csv or .parquet)
//! [set]                      # optional: keys set in every cell
//! "sim.distance_m" = 40000
//! [[axis]]                   # one axis: every key gets the same value in a cell
//! keys = ["follower.desired_gap_m", "follower.initial_gap_m"]
//! values = [6, 12, 24]
//! ```

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context};
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;

/// What each cell runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunKind {
    Compare,
    Simulate,
    /// `leadpredict-sumo run` on a SUMO scenario file (its TOML, not a core scenario); the
    /// cell's top-level `seed` is SUMO's traffic seed and the sensor seed (`run --seed`).
    Sumo,
}

impl RunKind {
    /// The scenario key the plan's `seeds` set.
    pub fn seed_key(self) -> &'static str {
        match self {
            RunKind::Compare | RunKind::Simulate => "sim.seed",
            RunKind::Sumo => "seed",
        }
    }
}

/// One axis: the dotted scenario keys it sets (all to the same value) and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    pub keys: Vec<String>,
    pub values: Vec<toml::Value>,
}

/// A grid as a plan file holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub run: RunKind,
    pub scenarios: Vec<PathBuf>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seeds: Vec<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub out: Option<PathBuf>,
    /// Keys set in every cell, in key order.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub set: toml::Table,
    #[serde(default, rename = "axis", skip_serializing_if = "Vec::is_empty")]
    pub axes: Vec<Axis>,
}

/// One run of a grid: a base scenario file and the keys set on it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Stable name of the cell (scenario file stem and every value set by an axis), the key a
    /// study uses to skip cells it has already run.
    pub id: String,
    pub scenario: PathBuf,
    /// Every key set, `set` first, then the axes in order.
    pub overrides: Vec<(String, toml::Value)>,
}

impl Grid {
    /// Reads a plan file; scenario and output paths become relative to the current directory.
    pub fn load(path: &Path) -> anyhow::Result<Grid> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read plan", path.display()))?;
        Grid::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> anyhow::Result<Grid> {
        let mut grid: Grid =
            toml::from_str(text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        for s in &mut grid.scenarios {
            *s = base.join(&*s);
        }
        if let Some(out) = &mut grid.out {
            *out = base.join(&*out);
        }
        grid.check()
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        Ok(grid)
    }

    fn check(&self) -> anyhow::Result<()> {
        if self.scenarios.is_empty() {
            bail!("field `scenarios`: give at least one scenario file");
        }
        for (i, axis) in self.axes.iter().enumerate() {
            if axis.keys.is_empty() || axis.values.is_empty() {
                bail!(
                    "field `axis` #{}: needs at least one key and one value",
                    i + 1
                );
            }
            for key in &axis.keys {
                check_key(key).map_err(|e| anyhow!("field `axis` #{}: {e}", i + 1))?;
            }
        }
        for key in self.set.keys() {
            check_key(key).map_err(|e| anyhow!("field `set`: {e}"))?;
        }
        Ok(())
    }

    /// The axes, with `seeds` as a last axis on the seed key ([`RunKind::seed_key`]).
    fn all_axes(&self) -> Vec<Axis> {
        let mut axes = self.axes.clone();
        if !self.seeds.is_empty() {
            axes.push(Axis {
                keys: vec![self.run.seed_key().into()],
                values: self
                    .seeds
                    .iter()
                    .map(|&s| toml::Value::Integer(s as i64))
                    .collect(),
            });
        }
        axes
    }

    /// Every cell: scenarios outermost, then the axes in order, the last varying fastest.
    pub fn cells(&self) -> Vec<Cell> {
        let axes = self.all_axes();
        // Every combination of value indices, the last axis fastest.
        let combos = axes.iter().fold(vec![Vec::new()], |acc, axis| {
            acc.into_iter()
                .flat_map(|prefix: Vec<usize>| {
                    (0..axis.values.len()).map(move |i| [prefix.as_slice(), &[i]].concat())
                })
                .collect::<Vec<_>>()
        });
        let mut cells = Vec::new();
        for scenario in &self.scenarios {
            let stem = scenario
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            for combo in &combos {
                let mut overrides: Vec<(String, toml::Value)> = self
                    .set
                    .iter()
                    .map(|(k, v)| (k.clone(), v.clone()))
                    .collect();
                let mut id = stem.clone();
                for (axis, &i) in axes.iter().zip(combo) {
                    let value = &axis.values[i];
                    id.push_str(&format!(" {}={value}", axis.keys[0]));
                    overrides.extend(axis.keys.iter().map(|k| (k.clone(), value.clone())));
                }
                cells.push(Cell {
                    id,
                    scenario: scenario.clone(),
                    overrides,
                });
            }
        }
        cells
    }
}

fn check_key(key: &str) -> anyhow::Result<()> {
    if key.split('.').any(|part| part.trim().is_empty()) {
        bail!("key `{key}`: give a dotted scenario key such as `follower.desired_gap_m`");
    }
    Ok(())
}

impl Cell {
    /// The cell's scenario: the base file with its keys set, validated like any scenario file
    /// (an unknown key or a bad value is refused naming the file, the cell and the field).
    pub fn scenario(&self) -> anyhow::Result<Scenario> {
        let text = toml::to_string(&self.table()?)?;
        Scenario::parse(&text, &self.scenario).map_err(|e| anyhow!("cell `{}`: {e}", self.id))
    }

    /// The base file as a TOML table with the cell's keys set, not validated (a `sumo` cell's
    /// file is `leadpredict-sumo`'s, which checks it).
    pub fn table(&self) -> anyhow::Result<toml::Table> {
        let text = std::fs::read_to_string(&self.scenario)
            .with_context(|| format!("{}: cannot read scenario", self.scenario.display()))?;
        let mut table: toml::Table =
            toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", self.scenario.display()))?;
        for (key, value) in &self.overrides {
            set_key(&mut table, key, value.clone())
                .map_err(|e| anyhow!("{}: cell `{}`: {e}", self.scenario.display(), self.id))?;
        }
        Ok(table)
    }
}

/// Sets `a.b.c = value` in `table`, creating the tables on the way.
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> anyhow::Result<()> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().expect("split gives one part");
    let mut t = table;
    for part in parts {
        let entry = t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| anyhow!("key `{key}`: `{part}` is not a table"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(text: &str) -> Grid {
        Grid::parse(text, Path::new("plans/p.toml")).unwrap()
    }

    #[test]
    fn cells_are_the_product_last_axis_fastest() {
        let g = grid(
            r#"run = "compare"
scenarios = ["a.toml", "b.toml"]
seeds = [1, 2]
[[axis]]
keys = ["follower.desired_gap_m"]
values = [6, 12, 24]
"#,
        );
        let cells = g.cells();
        assert_eq!(cells.len(), 2 * 3 * 2);
        assert_eq!(cells[0].id, "a follower.desired_gap_m=6 sim.seed=1");
        assert_eq!(cells[1].id, "a follower.desired_gap_m=6 sim.seed=2");
        assert_eq!(cells[11].id, "b follower.desired_gap_m=24 sim.seed=2");
        assert_eq!(cells[6].scenario, Path::new("plans/b.toml"));
        let ids: std::collections::HashSet<_> = cells.iter().map(|c| &c.id).collect();
        assert_eq!(ids.len(), cells.len(), "ids must be unique");
    }

    /// Fails if `seeds` of a SUMO plan set the core's `sim.seed` (which leadpredict-sumo refuses).
    #[test]
    fn sumo_plans_seed_the_top_level_seed() {
        let g = grid("run = \"sumo\"\nscenarios = [\"s.toml\"]\nseeds = [4, 5]\n");
        let cells = g.cells();
        assert_eq!(cells[1].id, "s seed=5");
        assert_eq!(
            cells[1].overrides,
            [("seed".to_string(), toml::Value::Integer(5))]
        );
    }

    #[test]
    fn no_axes_is_one_cell_per_scenario() {
        let g = grid("run = \"simulate\"\nscenarios = [\"a.toml\"]\n");
        assert_eq!(g.cells().len(), 1);
    }

    #[test]
    fn bad_plans_name_the_file_and_field() {
        let err = Grid::parse("run = \"compare\"\nscenarios = []\n", Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("p.toml") && err.contains("scenarios"), "{err}");
        let err = Grid::parse(
            "run = \"compare\"\nscenarios = [\"a.toml\"]\n[[axis]]\nkeys = [\"a..b\"]\nvalues = [1]\n",
            Path::new("p.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("axis") && err.contains("a..b"), "{err}");
        let err = Grid::parse(
            "run = \"fly\"\nscenarios = [\"a.toml\"]\n",
            Path::new("p.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("p.toml") && err.contains("fly"), "{err}");
    }

    #[test]
    fn set_key_creates_tables_and_refuses_a_value_as_table() {
        let mut t = toml::Table::new();
        set_key(&mut t, "sim.seed", toml::Value::Integer(3)).unwrap();
        assert_eq!(t["sim"]["seed"].as_integer(), Some(3));
        assert!(set_key(&mut t, "sim.seed.x", toml::Value::Integer(1)).is_err());
    }
}
