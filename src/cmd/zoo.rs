//! `leadpredict zoo --out DIR`: the leader zoo, a validation set of leader logs from designs our
//! predictors were not built on.
//!
//! Every design of [`LeaderModel`] (ours, CC and LACC, and the zoo's PI, DP eco-driving and human
//! driver) drives `--per-cell` trucks on each of four roads: the two bundled VECTO profiles and two
//! synthetic hilly ones (built with [`RoadBuilder`], written next to the logs so that
//! `evaluate --road` reads them). Each truck is a vecto40t with 1 s shift traction interruption,
//! mass 25-60 t, set speed 75-89 km/h, v_DHSC 3-7 km/h above it, drag area and rolling resistance
//! varied by -15..+15 % and -15..+20 %, and its design's parameters drawn from wide ranges; all drawn
//! from a generator seeded by `--seed` and the log name, so the set is reproducible. The log is
//! the leader as the radar of an ACC truck 24 m behind saw it (`leader_log.csv` of `simulate`), plus
//! the leader's `gear`. The recording truck has more power per mass than any zoo truck
//! (`observer_truck`), so no log has gaps and every log replays.
//!
//! The split: in every (design, road) cell the trucks alternate between `tune` and `holdout`,
//! starting from a parity given by a hash of the cell's name, so about half of the logs are in each
//! part and every design and road appears in both. Tune predictors on `tune` only; report on
//! `holdout`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::control::{make_leader, LeaderModel, LeaderTuning, SetSpeeds};
use crate::follow::GapAcc;
use crate::report::{ensure_dir, write_json};
use crate::road::{Road, RoadBuilder};
use crate::sensor::SensorConfig;
use crate::sim::{leader_log_rows, run_follower, run_leader, Clock, FollowerStart, LeaderRun};
use crate::units::kmh;
use crate::vehicle::presets;

/// The observer's gap [m] and the log period [s], as in the bundled scenarios.
const OBSERVER_GAP_M: f64 = 24.0;
const LOG_DT_S: f64 = 1.0;
/// Masses of the zoo trucks [kg].
const MASS_RANGE_KG: (f64, f64) = (25_000.0, 60_000.0);
const DT_S: f64 = 0.1;
/// Shift traction interruption of every zoo truck [s] (AMTs: about 1 s).
const SHIFT_INTERRUPTION_S: f64 = 1.0;

#[derive(Debug, Clone, clap::Args)]
pub struct ZooArgs {
    /// Output directory (logs, roads, zoo.csv, zoo.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Directory of the bundled road profiles.
    #[arg(long, default_value = "scenarios/roads")]
    pub roads: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trucks per (design, road) cell (>= 2 so that each cell is in both parts of the split).
    #[arg(long, default_value_t = 2)]
    pub per_cell: usize,
}

/// One row of the index.
#[derive(Debug, Clone, Serialize)]
pub struct ZooEntry {
    pub log: String,
    pub road: String,
    pub controller: &'static str,
    /// The family in the log's `controller` column (`cc` reactive, `lacc` map-reading).
    pub family: &'static str,
    pub mass_kg: f64,
    pub v_cc_kmh: f64,
    pub v_dhsc_kmh: f64,
    pub cd_a_m2: f64,
    pub c_r: f64,
    pub shift_interruption_s: f64,
    /// The design's parameters, `key=value` separated by `;`.
    pub params: String,
    pub split: &'static str,
}

/// FNV-1a: a stable hash (std's hasher may change between releases).
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A synthetic road of `km` kilometres of constant-grade segments `len_m` long with grades up to
/// `max_grade`, seeded.
pub fn synthetic_road(name: &str, km: f64, len_m: (f64, f64), max_grade: f64, seed: u64) -> Road {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut b = RoadBuilder::new(name, 10.0).flat(1000.0);
    let mut total = 1000.0;
    while total < km * 1000.0 {
        let len = rng.gen_range(len_m.0..len_m.1);
        // Half the segments gentle, as on real roads, so that set speeds are held in between.
        let g = if rng.gen_bool(0.5) {
            rng.gen_range(-0.01..0.01)
        } else {
            rng.gen_range(-max_grade..max_grade)
        };
        b = b.ramp(len, g);
        total += len;
    }
    b.flat(1000.0).build()
}

fn write_road(road: &Road, path: &Path, how: &str) -> anyhow::Result<()> {
    let mut out = format!("# {how}\ns_m,grade\n");
    for (s, g) in road.bins() {
        out.push_str(&format!("{s},{g:.6}\n"));
    }
    std::fs::write(path, out).with_context(|| format!("{}: cannot write", path.display()))
}

/// The four roads: (file name in `out`, road).
fn roads(args: &ZooArgs) -> anyhow::Result<Vec<(String, Road)>> {
    let mut list = Vec::new();
    for file in [
        "vecto301_long_haul_10m.csv",
        "vecto301_regional_delivery_10m.csv",
    ] {
        let src = args.roads.join(file);
        let road =
            Road::from_csv(&src).with_context(|| format!("bundled road {}", src.display()))?;
        std::fs::copy(&src, args.out.join(file))
            .with_context(|| format!("copying {}", src.display()))?;
        list.push((file.to_string(), road));
    }
    let synthetic = [
        ("hilly_rolling", 40.0, (300.0, 1500.0), 0.04),
        ("hilly_mountain", 40.0, (800.0, 3000.0), 0.065),
    ];
    for (k, (name, km, len, grade)) in synthetic.into_iter().enumerate() {
        let road = synthetic_road(name, km, len, grade, args.seed.wrapping_add(k as u64));
        let file = format!("{name}.csv");
        let how = format!(
            "synthetic road of `leadpredict zoo --seed {}`: {km} km of constant-grade segments \
             {}-{} m long, grades up to {:.1} %",
            args.seed,
            len.0,
            len.1,
            100.0 * grade
        );
        write_road(&road, &args.out.join(&file), &how)?;
        list.push((file, road));
    }
    Ok(list)
}

/// One truck of the zoo, all drawn from `rng`.
struct Draw {
    model: LeaderModel,
    entry: ZooEntry,
    tuning: LeaderTuning,
    speeds: SetSpeeds,
    params: crate::vehicle::TruckParams,
}

fn draw(model: LeaderModel, road_file: &str, log: String, split: &'static str, seed: u64) -> Draw {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ fnv1a(&log));
    let mut p = vecto40t_loaded_to(
        (rng.gen_range(MASS_RANGE_KG.0 / 1e3..MASS_RANGE_KG.1 / 1e3) * 10.0).round() * 100.0,
    );
    p.cd_a_m2 *= rng.gen_range(0.85..1.15);
    p.c_r *= rng.gen_range(0.85..1.2);
    p.shift.interruption_s = SHIFT_INTERRUPTION_S;
    let v_cc_kmh = (rng.gen_range(75.0..89.0f64) * 2.0).round() / 2.0;
    let v_dhsc_kmh = v_cc_kmh + rng.gen_range(3.0..7.0f64).round();
    let mut tuning = LeaderTuning::default();
    let params = match model {
        LeaderModel::Cc | LeaderModel::Lacc => "default".to_string(),
        LeaderModel::Pi => {
            let c = &mut tuning.pi;
            c.kp = rng.gen_range(0.15..0.6);
            c.ki = rng.gen_range(0.01..0.04);
            c.kp_brake = rng.gen_range(0.3..1.0);
            c.ki_brake = rng.gen_range(0.02..0.1);
            c.mass_error = rng.gen_range(-0.2..0.2);
            format!(
                "kp={:.3};ki={:.4};kp_brake={:.3};ki_brake={:.4};mass_error={:.3}",
                c.kp, c.ki, c.kp_brake, c.ki_brake, c.mass_error
            )
        }
        LeaderModel::Eco => {
            let c = &mut tuning.eco;
            c.time_weight = rng.gen_range(0.7..1.5);
            c.max_dip_kmh = rng.gen_range(6.0..12.0);
            c.preview_m = rng.gen_range(1500.0..3000.0f64).round();
            format!(
                "time_weight={:.3};max_dip_kmh={:.2};preview_m={}",
                c.time_weight, c.max_dip_kmh, c.preview_m
            )
        }
        LeaderModel::Human => {
            let c = &mut tuning.human;
            c.reaction_s = rng.gen_range(0.6..1.6);
            c.wander_kmh = rng.gen_range(0.5..2.5);
            c.climb_loss_kmh_per_pct = rng.gen_range(1.0..3.0);
            c.seed = rng.gen();
            format!(
                "reaction_s={:.2};wander_kmh={:.2};climb_loss_kmh_per_pct={:.2};seed={}",
                c.reaction_s, c.wander_kmh, c.climb_loss_kmh_per_pct, c.seed
            )
        }
    };
    let speeds = SetSpeeds {
        v_cc: kmh(v_cc_kmh),
        v_dhsc: kmh(v_dhsc_kmh),
    };
    let family = make_leader(model, speeds, &tuning).kind().as_str();
    Draw {
        model,
        entry: ZooEntry {
            log,
            road: road_file.to_string(),
            controller: model.as_str(),
            family,
            mass_kg: p.mass_kg,
            v_cc_kmh,
            v_dhsc_kmh,
            cd_a_m2: p.cd_a_m2,
            c_r: p.c_r,
            shift_interruption_s: p.shift.interruption_s,
            params,
            split,
        },
        tuning,
        speeds,
        params: p,
    }
}

/// The recording truck: a vecto40t loaded to the zoo's lightest mass, so that it has more power
/// per mass than any truck it records and keeps it in radar range up every climb. The radar
/// readings, and so the log, do not depend on the observer's own motion while it sees the leader;
/// with the 40 t observer, 5 logs lost the leader for 94-866 s behind lighter trucks, and a
/// replayed leader must be recorded without gaps.
fn observer_truck() -> crate::vehicle::TruckParams {
    vecto40t_loaded_to(MASS_RANGE_KG.0)
}

/// The vecto40t at `mass_kg`, its service brake scaled with the mass (0.6 g, as the preset's).
fn vecto40t_loaded_to(mass_kg: f64) -> crate::vehicle::TruckParams {
    let mut p = presets::vecto40t();
    p.mass_kg = mass_kg;
    p.service_brake_max_force_n = 0.6 * p.mass_kg * p.g;
    p
}

/// Drives one zoo truck with an ACC observer behind it and writes its log.
fn drive(d: &Draw, road: &Road, out: &Path, seed: u64) -> anyhow::Result<()> {
    let distance_m = road.end() - road.start() - OBSERVER_GAP_M;
    let clock = Clock {
        dt: DT_S,
        duration_s: 3.0 * distance_m / d.speeds.v_cc + 600.0,
        distance_m,
    };
    let mut controller = make_leader(d.model, d.speeds, &d.tuning);
    let leader: LeaderRun = run_leader(
        road,
        d.params.clone(),
        controller.as_mut(),
        road.start() + OBSERVER_GAP_M,
        d.speeds.v_cc,
        &clock,
        |_| {},
    );
    let start = FollowerStart {
        params: observer_truck(),
        gap_m: OBSERVER_GAP_M,
        v0: d.speeds.v_cc,
        control_dt: 1.0,
        // The logs record the leader; the observer's own drag does not enter them.
        drafting: None,
    };
    // The observer: the bundled scenarios' radar noise.
    let sensors = SensorConfig {
        radar_speed_std: 0.125,
        radar_gap_std: 0.1,
        ..Default::default()
    };
    let mut acc = GapAcc::new(OBSERVER_GAP_M, d.speeds.v_dhsc + kmh(5.0));
    let follower = run_follower(road, &leader, &start, &mut acc, &sensors, seed, &clock);
    let mut text = String::from("t_s,position_m,speed_mps,true_speed_mps,controller,gear\n");
    for row in leader_log_rows(&leader, &follower, LOG_DT_S) {
        let k = (row.t_s / DT_S).round() as usize;
        text.push_str(&format!(
            "{},{:.3},{:.4},{:.4},{},{}\n",
            row.t_s,
            row.position_m,
            row.speed_mps,
            row.true_speed_mps,
            row.controller,
            leader.at(k).gear + 1
        ));
    }
    let path = out.join(&d.entry.log);
    std::fs::write(&path, text).with_context(|| format!("{}: cannot write", path.display()))
}

/// Writes the zoo and returns its index.
pub fn run(args: &ZooArgs) -> anyhow::Result<Vec<ZooEntry>> {
    anyhow::ensure!(
        args.per_cell >= 2,
        "--per-cell must be >= 2 so that every cell is split"
    );
    ensure_dir(&args.out)?;
    let roads = roads(args)?;
    let mut draws = Vec::new();
    for model in LeaderModel::ALL {
        for (road_file, _) in &roads {
            let stem = road_file.trim_end_matches(".csv");
            let cell = format!("{}_{stem}", model.as_str());
            let parity = (fnv1a(&cell) % 2) as usize;
            for i in 0..args.per_cell {
                let split = if (i + parity).is_multiple_of(2) {
                    "tune"
                } else {
                    "holdout"
                };
                let log = format!("{cell}_{i}.csv");
                draws.push((
                    draw(model, road_file, log, split, args.seed),
                    road_file.clone(),
                ));
            }
        }
    }
    draws
        .par_iter()
        .enumerate()
        .map(|(k, (d, road_file))| {
            let road = &roads.iter().find(|r| &r.0 == road_file).expect("listed").1;
            drive(d, road, &args.out, args.seed.wrapping_add(k as u64))
        })
        .collect::<anyhow::Result<Vec<()>>>()?;
    let entries: Vec<ZooEntry> = draws.into_iter().map(|(d, _)| d.entry).collect();
    let mut w = csv::Writer::from_path(args.out.join("zoo.csv"))
        .with_context(|| format!("writing {}", args.out.join("zoo.csv").display()))?;
    for e in &entries {
        w.serialize(e)?;
    }
    w.flush()?;
    write_json(&args.out.join("zoo.json"), &entries)?;
    Ok(entries)
}

/// One log of a written zoo, read back for the predictors' studies.
#[derive(Debug, Clone)]
pub struct ZooLog {
    /// The log's file name in the zoo directory.
    pub name: String,
    /// The leader design (`cc`, `lacc`, `pi`, `eco`, `human`).
    pub design: String,
    pub held_out: bool,
    pub road: std::sync::Arc<Road>,
    pub log: crate::evaluate::LeaderLog,
}

/// Reads `DIR/zoo.csv` and the logs and roads it lists; `held_out` picks the part (None: both).
/// Errors name the index file and its line, or the log.
pub fn read(dir: &Path, held_out: Option<bool>) -> anyhow::Result<Vec<ZooLog>> {
    let index = dir.join("zoo.csv");
    let mut reader = csv::Reader::from_path(&index)
        .with_context(|| format!("{}: cannot read the zoo index", index.display()))?;
    let header = reader.headers()?.clone();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow::anyhow!("{}:1: header lacks column `{name}`", index.display()))
    };
    let (log_c, road_c, design_c, split_c) = (
        column("log")?,
        column("road")?,
        column("controller")?,
        column("split")?,
    );
    let mut roads: Vec<(String, std::sync::Arc<Road>)> = Vec::new();
    let mut out = Vec::new();
    for (k, record) in reader.records().enumerate() {
        let line = k + 2;
        let record = record.with_context(|| format!("{}:{line}", index.display()))?;
        let field = |c: usize| record.get(c).unwrap_or("").to_string();
        let split = field(split_c);
        let is_held_out = match split.as_str() {
            "holdout" => true,
            "tune" => false,
            other => anyhow::bail!(
                "{}:{line}: column `split`: `{other}` is neither `tune` nor `holdout`",
                index.display()
            ),
        };
        if held_out.is_some_and(|h| h != is_held_out) {
            continue;
        }
        let road_file = field(road_c);
        let road = match roads.iter().find(|(f, _)| *f == road_file) {
            Some((_, r)) => r.clone(),
            None => {
                let r = std::sync::Arc::new(
                    Road::from_csv(dir.join(&road_file))
                        .with_context(|| format!("{}:{line}: column `road`", index.display()))?,
                );
                roads.push((road_file, r.clone()));
                r
            }
        };
        let name = field(log_c);
        out.push(ZooLog {
            log: crate::evaluate::LeaderLog::load(&dir.join(&name))?,
            name,
            design: field(design_c),
            held_out: is_held_out,
            road,
        });
    }
    Ok(out)
}
