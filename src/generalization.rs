//! `study generalization`: the predictors on the [`leader_set`](crate::leader_set) — leaders
//! they were not built around — and, with `--zoo DIR`, on the logs of a leader zoo (`leadpredict
//! zoo`: designs other than ours), scored like `evaluate` (train until 1200 s, then thesis mode
//! and 150 s horizon mode), with the acceptance figures of issue 11 over the chosen part of each
//! set, per set and per zoo design.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use crate::control::SetSpeeds;
use crate::evaluate::{evaluate_log, LeaderLog};
use crate::leader_set;
use crate::predict;
use crate::predict::prior_fallback::UntrainedFallback;
use crate::report::{ensure_dir, write_csv, write_json};
use crate::road::Road;
use crate::sysid::stats;
use crate::vehicle::presets;

/// Logs count towards the 60-150 s figures only where constant speed is off by this much
/// [m/s]: on a near-flat drive there is nothing to predict.
pub const MIN_CONSTANT_RMSE: f64 = 1.0;
/// Training ends at `--train-until` or at this fraction of the log's duration, whichever comes
/// first: the zoo's logs on the 26 km regional road last 1060-1290 s, shorter than the 1200 s
/// of training; 60 % leaves them 400-500 s of test (every other log is unchanged).
pub const MAX_TRAIN_FRACTION: f64 = 0.6;
/// The zoo's designs that are not ours.
pub const OTHER_DESIGNS: [&str; 3] = ["pi", "eco", "human"];
/// Suffix of a predictor name (`auto+prior`) that builds it as a follower of our 40 t truck at
/// the default set speeds would, with the truck prior (`predict::make_for_follower`).
pub const WITH_PRIOR: &str = "+prior";

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Part {
    Tune,
    Holdout,
    All,
}

#[derive(Debug, Clone, clap::Args)]
pub struct GeneralizationArgs {
    /// Which part of the set to score: the tuning part or the held-out part.
    #[arg(long, value_enum, default_value_t = Part::Holdout)]
    pub part: Part,
    /// Predictors to score (comma separated names of `evaluate --predictor`; `NAME+prior`: as a
    /// follower of our 40 t truck builds it, with the truck prior).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "switched_arx,switched_greybox,learned,auto,ensemble"
    )]
    pub predictors: Vec<String>,
    #[arg(long, default_value_t = 1200.0)]
    pub train_until: f64,
    /// Only the first N cases of the part (quick looks).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Also write each case's leader log to DIR/case_NN.csv (the `evaluate` format).
    #[arg(long)]
    pub write_logs: Option<std::path::PathBuf>,
    /// Also score the logs of the leader zoo in DIR (written by `leadpredict zoo --out DIR`),
    /// the same part of its split.
    #[arg(long)]
    pub zoo: Option<PathBuf>,
    /// Score the zoo only, not the leader set.
    #[arg(long, requires = "zoo")]
    pub zoo_only: bool,
    /// Output directory for generalization_cases.csv, generalization_summary.csv and
    /// generalization.json.
    #[arg(long, default_value = crate::study::DEFAULT_OUT)]
    pub out: std::path::PathBuf,
}

#[derive(Debug, Clone, Serialize)]
pub struct CaseScore {
    /// `set` (the leader set) or `zoo`.
    pub source: &'static str,
    /// The leader's design: `cc`, `lacc` (ours) or a zoo design.
    pub design: String,
    /// The case number of the set or the zoo log's file name.
    pub case: String,
    pub label: String,
    /// Where training ended [s].
    pub train_until_s: f64,
    pub predictor: String,
    pub thesis_nrmse: f64,
    pub rmse_60_150: f64,
    pub constant_rmse_60_150: f64,
    /// rmse_60_150 / constant_rmse_60_150 - 1 (negative: better than constant).
    pub change_60_150: f64,
    /// Fractions of horizon-mode truths within 1 and 2 predicted std (ensemble only).
    pub within_1_std: Option<f64>,
    pub within_2_std: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PredictorSummary {
    pub predictor: String,
    /// Which cases: `set`, `zoo`, `zoo other designs` (pi, eco, human) or `zoo DESIGN`.
    pub group: String,
    /// Logs where constant speed's 60-150 s RMSE is at least [`MIN_CONSTANT_RMSE`].
    pub logs: usize,
    pub median_change_60_150: f64,
    pub worst_change_60_150: f64,
    pub median_thesis_nrmse: f64,
    pub median_within_1_std: Option<f64>,
    pub median_within_2_std: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct GeneralizationStudy {
    pub part: String,
    pub cases: Vec<CaseScore>,
    pub summaries: Vec<PredictorSummary>,
}

impl std::fmt::Display for GeneralizationStudy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "leader set, {} part", self.part)?;
        writeln!(
            f,
            "{:>4}  {:<18} {:>7} {:>9} {:>9} {:>8} {:>6} {:>6}  leader",
            "case", "predictor", "NRMSE", "60-150", "constant", "change", "1 std", "2 std"
        )?;
        let mut last_group = String::new();
        let pct = |x: Option<f64>| x.map_or("-".into(), |x| format!("{:.0} %", 100.0 * x));
        for c in &self.cases {
            writeln!(
                f,
                "{:>4}  {:<18} {:>7.3} {:>9.3} {:>9.3} {:>+7.1}% {:>6} {:>6}  {}",
                c.case,
                c.predictor,
                c.thesis_nrmse,
                c.rmse_60_150,
                c.constant_rmse_60_150,
                100.0 * c.change_60_150,
                pct(c.within_1_std),
                pct(c.within_2_std),
                c.label
            )?;
        }
        writeln!(
            f,
            "over logs with constant 60-150 s RMSE >= {MIN_CONSTANT_RMSE} m/s:"
        )?;
        for s in &self.summaries {
            if s.group != last_group {
                writeln!(f, " {}:", s.group)?;
                last_group.clone_from(&s.group);
            }
            writeln!(
                f,
                "  {:<18} {} logs: 60-150 s RMSE vs constant median {:+.1} %, worst {:+.1} %; \
                 thesis NRMSE median {:.3}; within 1/2 std median {} / {}",
                s.predictor,
                s.logs,
                100.0 * s.median_change_60_150,
                100.0 * s.worst_change_60_150,
                s.median_thesis_nrmse,
                pct(s.median_within_1_std),
                pct(s.median_within_2_std)
            )?;
        }
        Ok(())
    }
}

/// A leader log to score, from the leader set or the zoo.
struct Case {
    source: &'static str,
    design: String,
    case: String,
    label: String,
    road: Arc<Road>,
    log: LeaderLog,
}

impl Case {
    fn train_until(&self, train_until: f64) -> f64 {
        let (t0, t1) = (self.log.t[0], self.log.t[self.log.len() - 1]);
        train_until.min(t0 + MAX_TRAIN_FRACTION * (t1 - t0))
    }
}

/// The predictor `name` as the study scores it: a name of [`predict::make`], or `NAME+prior`
/// ([`WITH_PRIOR`]): NAME as a follower of our 40 t truck at the default set speeds builds it.
pub fn make_predictor(name: &str, road: Arc<Road>) -> Result<Box<dyn predict::Predictor>, String> {
    match name.strip_suffix(WITH_PRIOR) {
        Some(base) => predict::make_for_follower(
            base,
            road,
            UntrainedFallback::TruckPrior,
            &presets::vecto40t(),
            SetSpeeds::default(),
        ),
        None => predict::make(name, road),
    }
}

fn score_case(case: &Case, name: &str, train_until: f64) -> anyhow::Result<CaseScore> {
    let mut p = make_predictor(name, case.road.clone()).map_err(|e| anyhow::anyhow!(e))?;
    let train_until = case.train_until(train_until);
    let r = evaluate_log(&case.log, p.as_mut(), train_until, 150.0)
        .map_err(|e| e.context(format!("{} case {}", case.source, case.case)))?;
    let h = &r.horizon_mode;
    Ok(CaseScore {
        source: case.source,
        design: case.design.clone(),
        case: case.case.clone(),
        label: case.label.clone(),
        train_until_s: train_until,
        predictor: name.to_string(),
        thesis_nrmse: r.thesis_mode.nrmse,
        rmse_60_150: h.rmse_60_150,
        constant_rmse_60_150: h.constant_rmse_60_150,
        change_60_150: h.rmse_60_150 / h.constant_rmse_60_150 - 1.0,
        within_1_std: h.band.as_ref().map(|b| b.within_1_std),
        within_2_std: h.band.as_ref().map(|b| b.within_2_std),
    })
}

/// The cases of the chosen part: the leader set's (unless `--zoo-only`) and the zoo's.
fn cases(args: &GeneralizationArgs) -> anyhow::Result<Vec<Case>> {
    let mut out = Vec::new();
    if !args.zoo_only {
        let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
        let roads = leader_set::roads(manifest)?;
        let indices = (0..leader_set::CASES)
            .filter(|&i| match args.part {
                Part::Tune => i < leader_set::TUNE_CASES,
                Part::Holdout => i >= leader_set::TUNE_CASES,
                Part::All => true,
            })
            .take(args.limit.unwrap_or(usize::MAX));
        for i in indices {
            let case = leader_set::case(i, &roads);
            if let Some(dir) = &args.write_logs {
                std::fs::create_dir_all(dir)?;
                case.log.write_csv(&dir.join(format!("case_{i:02}.csv")))?;
            }
            out.push(Case {
                source: "set",
                design: case.controller.as_str().to_string(),
                case: i.to_string(),
                label: case.label,
                road: case.road,
                log: case.log,
            });
        }
    }
    if let Some(dir) = &args.zoo {
        let held_out = match args.part {
            Part::Tune => Some(false),
            Part::Holdout => Some(true),
            Part::All => None,
        };
        let logs = crate::cmd::zoo::read(dir, held_out)?;
        for z in logs.into_iter().take(args.limit.unwrap_or(usize::MAX)) {
            out.push(Case {
                source: "zoo",
                label: format!("zoo {} on {}", z.design, z.road.name()),
                design: z.design,
                case: z.name,
                road: z.road,
                log: z.log,
            });
        }
    }
    Ok(out)
}

pub fn run(args: &GeneralizationArgs) -> anyhow::Result<GeneralizationStudy> {
    let all = cases(args)?;
    let bar = crate::cmd::progress_bar(
        "study generalization",
        (all.len() * args.predictors.len()) as u64,
    );
    let mut cases = Vec::new();
    for case in &all {
        for name in &args.predictors {
            cases.push(score_case(case, name, args.train_until)?);
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let summaries = summaries(&args.predictors, &cases);
    let study = GeneralizationStudy {
        part: format!("{:?}", args.part).to_lowercase(),
        cases,
        summaries,
    };
    ensure_dir(&args.out)?;
    write_csv(&args.out.join("generalization_cases.csv"), &study.cases)?;
    write_csv(
        &args.out.join("generalization_summary.csv"),
        &study.summaries,
    )?;
    write_json(&args.out.join("generalization.json"), &study)?;
    Ok(study)
}

/// Every predictor's summary over each group of cases that has any: the set, the zoo, the zoo's
/// other designs, and each zoo design.
pub fn summaries(predictors: &[String], cases: &[CaseScore]) -> Vec<PredictorSummary> {
    let mut designs: Vec<&str> = cases
        .iter()
        .filter(|c| c.source == "zoo")
        .map(|c| c.design.as_str())
        .collect();
    designs.sort_unstable();
    designs.dedup();
    type Member = Box<dyn Fn(&CaseScore) -> bool>;
    let mut groups: Vec<(String, Member)> = vec![
        ("set".into(), Box::new(|c: &CaseScore| c.source == "set")),
        ("zoo".into(), Box::new(|c: &CaseScore| c.source == "zoo")),
        (
            "zoo other designs".into(),
            Box::new(|c: &CaseScore| {
                c.source == "zoo" && OTHER_DESIGNS.contains(&c.design.as_str())
            }),
        ),
    ];
    for d in designs {
        let d = d.to_string();
        groups.push((
            format!("zoo {d}"),
            Box::new(move |c: &CaseScore| c.source == "zoo" && c.design == d),
        ));
    }
    let mut out = Vec::new();
    for (group, member) in &groups {
        let of_group: Vec<CaseScore> = cases.iter().filter(|c| member(c)).cloned().collect();
        if of_group.is_empty() {
            continue;
        }
        for name in predictors {
            out.push(summarize(name, group, &of_group));
        }
    }
    out
}

fn summarize(name: &str, group: &str, cases: &[CaseScore]) -> PredictorSummary {
    let counted: Vec<&CaseScore> = cases
        .iter()
        .filter(|c| c.predictor == name && c.constant_rmse_60_150 >= MIN_CONSTANT_RMSE)
        .collect();
    let of = |f: &dyn Fn(&CaseScore) -> f64| counted.iter().map(|c| f(c)).collect::<Vec<f64>>();
    let changes = of(&|c| c.change_60_150);
    let band = |f: &dyn Fn(&CaseScore) -> Option<f64>| {
        let xs: Vec<f64> = counted.iter().filter_map(|c| f(c)).collect();
        (!xs.is_empty()).then(|| stats::median(&xs))
    };
    PredictorSummary {
        predictor: name.to_string(),
        group: group.to_string(),
        logs: counted.len(),
        median_change_60_150: stats::median(&changes),
        worst_change_60_150: changes.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        median_thesis_nrmse: stats::median(&of(&|c| c.thesis_nrmse)),
        median_within_1_std: band(&|c| c.within_1_std),
        median_within_2_std: band(&|c| c.within_2_std),
    }
}
