//! `leadpredict-sumo paired BASELINE TREATMENT --seeds 1-10`: the same SUMO scenario run with two
//! scenario files on the same seeds (SUMO's traffic seed and the trucks' sensor seed alike), so
//! that each seed gives one paired difference; reports the follower fuel saving per seed, its mean
//! with a 95 % Student t interval, and the cut-ins of each run (runs that see different cut-ins
//! differ for reasons other than the change).
//!
//! Each run is a child process of this binary (`run --seed`): libsumo holds one simulation per
//! process, and a crash of one run names its seed instead of ending the study.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context};
use leadpredict::sysid::stats::{paired_mean, PairedMean};
use serde::Serialize;

use crate::brake_rule::{self, BrakeRule, Braking};

/// What one run contributes: the MPC followers' fuel and cut-ins.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RunFigures {
    /// Fuel of the MPC followers, summed (our fuel map) [g].
    pub followers_fuel_g: f64,
    /// Cut-ins the MPC followers saw, summed.
    pub cut_ins: usize,
    pub collisions: usize,
    /// Issue 12's 1.3x brake-energy rule over the run's MPC followers.
    pub brake_rule: BrakeRule,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct PairedSeed {
    pub seed: u64,
    pub baseline: RunFigures,
    pub treatment: RunFigures,
    /// 1 - treatment / baseline follower fuel.
    pub saving: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PairedStudy {
    pub baseline: String,
    pub treatment: String,
    pub seeds: Vec<PairedSeed>,
    /// Mean saving over the seeds with its 95 % interval (None with one seed).
    pub saving: Option<PairedMean>,
}

/// Parses `1-10`, `3` or `1,4,9` into seeds.
pub fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let bad = || format!("--seeds `{text}`: expected a range like 1-10 or a list like 1,4,9");
    let seeds: Vec<u64> = match text.split_once('-') {
        Some((a, b)) => {
            let (a, b): (u64, u64) = (
                a.trim().parse().with_context(bad)?,
                b.trim().parse().with_context(bad)?,
            );
            if b < a {
                bail!(bad());
            }
            (a..=b).collect()
        }
        None => text
            .split(',')
            .map(|s| s.trim().parse().with_context(bad))
            .collect::<anyhow::Result<_>>()?,
    };
    if seeds.is_empty() {
        bail!(bad());
    }
    Ok(seeds)
}

/// The figures of a run from its `summary.json`.
pub fn read_figures(summary: &Path) -> anyhow::Result<RunFigures> {
    let text = std::fs::read_to_string(summary)
        .with_context(|| format!("cannot read {}", summary.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a run summary", summary.display()))?;
    let trucks = v["trucks"]
        .as_array()
        .with_context(|| format!("{}: no `trucks` list", summary.display()))?;
    let followers: Vec<&serde_json::Value> =
        trucks.iter().filter(|t| t["controller"] == "mpc").collect();
    if followers.is_empty() {
        bail!(
            "{}: no MPC followers to compare (controller = \"mpc\")",
            summary.display()
        );
    }
    let braking: Vec<Braking> = trucks
        .iter()
        .map(|t| Braking {
            id: t["id"].as_str().unwrap_or_default().to_string(),
            mpc: t["controller"] == "mpc",
            brake_energy_kj: t["brake_energy_kj"].as_f64().unwrap_or(f64::NAN),
            cut_ins: t["cut_ins"].as_array().map_or(0, Vec::len),
            main_leader: t["main_leader"].as_str().map(str::to_string),
        })
        .collect();
    let mut fuel = 0.0;
    let mut cut_ins = 0;
    for t in &followers {
        fuel += t["fuel_model_g"].as_f64().with_context(|| {
            format!(
                "{}: truck {} has no fuel_model_g",
                summary.display(),
                t["id"]
            )
        })?;
        cut_ins += t["cut_ins"].as_array().map_or(0, Vec::len);
    }
    Ok(RunFigures {
        followers_fuel_g: fuel,
        cut_ins,
        collisions: v["collisions"].as_array().map_or(0, Vec::len),
        brake_rule: brake_rule::check(&braking),
    })
}

/// Runs `config` with `seed` through `exe run`, its outputs in `out`.
fn run_one(
    exe: &Path,
    config: &Path,
    seed: u64,
    out: &Path,
    end_s: Option<f64>,
) -> anyhow::Result<RunFigures> {
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(config)
        .arg("--out")
        .arg(out)
        .arg("--seed")
        .arg(seed.to_string());
    if let Some(end) = end_s {
        cmd.arg("--end").arg(end.to_string());
    }
    let output = cmd
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    std::fs::write(
        out.join("run.log"),
        [&output.stdout[..], &output.stderr[..]].concat(),
    )
    .ok();
    if !output.status.success() {
        bail!(
            "{} with seed {seed} failed ({}): {}",
            config.display(),
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    read_figures(&out.join("summary.json"))
}

/// The paired study: every seed with both files; writes `paired.csv` and `paired.json` into `out`.
pub fn run(
    baseline: &Path,
    treatment: &Path,
    seeds: &[u64],
    out: &Path,
    end_s: Option<f64>,
) -> anyhow::Result<PairedStudy> {
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    let bar = leadpredict::cmd::progress_bar("SUMO runs", 2 * seeds.len() as u64);
    let mut rows = Vec::new();
    for &seed in seeds {
        let dir = |arm: &str| -> anyhow::Result<PathBuf> {
            let d = out.join(format!("seed_{seed}")).join(arm);
            std::fs::create_dir_all(&d)
                .with_context(|| format!("cannot create {}", d.display()))?;
            Ok(d)
        };
        let b = run_one(&exe, baseline, seed, &dir("baseline")?, end_s)?;
        bar.inc(1);
        let t = run_one(&exe, treatment, seed, &dir("treatment")?, end_s)?;
        bar.inc(1);
        rows.push(PairedSeed {
            seed,
            baseline: b,
            treatment: t,
            saving: 1.0 - t.followers_fuel_g / b.followers_fuel_g,
        });
    }
    bar.finish_and_clear();
    let savings: Vec<f64> = rows.iter().map(|r| r.saving).collect();
    let study = PairedStudy {
        baseline: baseline.display().to_string(),
        treatment: treatment.display().to_string(),
        saving: paired_mean(&savings),
        seeds: rows,
    };
    write(&study, out)?;
    Ok(study)
}

fn write(study: &PairedStudy, out: &Path) -> anyhow::Result<()> {
    let csv_path = out.join("paired.csv");
    let mut w = csv::Writer::from_path(&csv_path)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    w.write_record([
        "seed",
        "baseline_followers_fuel_g",
        "treatment_followers_fuel_g",
        "saving",
        "baseline_cut_ins",
        "treatment_cut_ins",
        "baseline_collisions",
        "treatment_collisions",
        "baseline_brake_rule_over",
        "treatment_brake_rule_over",
        "baseline_brake_rule_checked",
        "treatment_brake_rule_checked",
    ])?;
    for r in &study.seeds {
        w.write_record([
            r.seed.to_string(),
            format!("{:.1}", r.baseline.followers_fuel_g),
            format!("{:.1}", r.treatment.followers_fuel_g),
            format!("{:.6}", r.saving),
            r.baseline.cut_ins.to_string(),
            r.treatment.cut_ins.to_string(),
            r.baseline.collisions.to_string(),
            r.treatment.collisions.to_string(),
            r.baseline.brake_rule.over.to_string(),
            r.treatment.brake_rule.over.to_string(),
            r.baseline.brake_rule.checked.to_string(),
            r.treatment.brake_rule.checked.to_string(),
        ])?;
    }
    w.flush()?;
    let json_path = out.join("paired.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(study)?)
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    Ok(())
}

/// The table printed after a study.
pub fn print(study: &PairedStudy) {
    println!(
        "baseline  {}\ntreatment {}",
        study.baseline, study.treatment
    );
    println!(
        "seed  baseline g  treatment g   saving  cut-ins b/t  collisions b/t  over {}x leader's braking b/t",
        brake_rule::MAX_RATIO
    );
    let rule = |b: &BrakeRule| format!("{}/{}", b.over, b.checked);
    for r in &study.seeds {
        println!(
            "{:4} {:11.0} {:12.0} {:7.2} %  {:5} / {:<5} {:4} / {:<4}       {:>5} / {}",
            r.seed,
            r.baseline.followers_fuel_g,
            r.treatment.followers_fuel_g,
            100.0 * r.saving,
            r.baseline.cut_ins,
            r.treatment.cut_ins,
            r.baseline.collisions,
            r.treatment.collisions,
            rule(&r.baseline.brake_rule),
            rule(&r.treatment.brake_rule)
        );
    }
    let total = |arm: fn(&PairedSeed) -> &BrakeRule| {
        let rules: Vec<&BrakeRule> = study.seeds.iter().map(arm).collect();
        let sum = |f: fn(&BrakeRule) -> usize| rules.iter().map(|b| f(b)).sum::<usize>();
        format!(
            "{} of {} followers ({} excepted for a cut-in)",
            sum(|b| b.over),
            sum(|b| b.checked),
            sum(|b| b.cut_in_excepted)
        )
    };
    println!(
        "braking over {}x their own leader's: baseline {}, treatment {}",
        brake_rule::MAX_RATIO,
        total(|r| &r.baseline.brake_rule),
        total(|r| &r.treatment.brake_rule)
    );
    match &study.saving {
        Some(p) => println!(
            "saving over {} seeds: mean {:.2} %, 95 % interval [{:.2}, {:.2}] %, std {:.2} points",
            p.n,
            100.0 * p.mean,
            100.0 * p.ci95_low,
            100.0 * p.ci95_high,
            100.0 * p.std
        ),
        None => println!("one seed: no interval"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_ranges_and_lists_and_bad_text_is_named() {
        assert_eq!(parse_seeds("1-4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        assert_eq!(parse_seeds("1, 4,9").unwrap(), vec![1, 4, 9]);
        for bad in ["4-1", "a-3", "", "1,,2"] {
            let e = parse_seeds(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("`{bad}`")), "{e}");
        }
    }

    #[test]
    fn figures_sum_the_mpc_followers_only() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("summary.json");
        std::fs::write(
            &path,
            r#"{"collisions": [{}], "trucks": [
                {"id": "a", "controller": "cc", "fuel_model_g": 1000.0, "cut_ins": [{}],
                 "brake_energy_kj": 100.0},
                {"id": "b", "controller": "mpc", "fuel_model_g": 200.0, "cut_ins": [{}, {}],
                 "brake_energy_kj": 900.0, "main_leader": "a"},
                {"id": "c", "controller": "mpc", "fuel_model_g": 300.5, "cut_ins": [],
                 "brake_energy_kj": 150.0, "main_leader": "a"}]}"#,
        )
        .unwrap();
        let f = read_figures(&path).unwrap();
        assert_eq!(f.followers_fuel_g, 500.5);
        assert_eq!((f.cut_ins, f.collisions), (2, 1));
        // c brakes 1.5x a; b is excepted for its cut-ins.
        let r = f.brake_rule;
        assert_eq!((r.checked, r.over, r.cut_in_excepted), (1, 1, 1));
        std::fs::write(&path, r#"{"trucks": [{"id": "a", "controller": "cc"}]}"#).unwrap();
        let e = read_figures(&path).unwrap_err().to_string();
        assert!(
            e.contains("summary.json") && e.contains("no MPC followers"),
            "{e}"
        );
    }
}
