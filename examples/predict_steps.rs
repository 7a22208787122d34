//! A driver for profiling one predictor alone (the `predict` benchmark also trains every other
//! predictor, which a profile would mix in): NAME (as `evaluate --predictor`, e.g. `auto`,
//! `auto+prior`) behind our LACC or CC leader of the long-haul scenario, trained on its first
//! 1200 s and then stepped (observe + 150 s prediction) through the rest, PASSES times.
//!
//! ```sh
//! cargo build --release --example predict_steps
//! perf record -g target/release/examples/predict_steps auto lacc 5
//! perf report --no-children --sort symbol
//! ```

use std::hint::black_box;
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

use leadpredict::control::ControllerKind;
use leadpredict::generalization;
use leadpredict::predict::{Horizon, Observation};
use leadpredict::study::{default_leader, long_haul_road};

const TRAIN: usize = 1200;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [name, leader, passes] = args.as_slice() else {
        eprintln!("usage: predict_steps NAME lacc|cc PASSES");
        return ExitCode::from(2);
    };
    let leader = match leader.as_str() {
        "lacc" => ControllerKind::Lacc,
        "cc" => ControllerKind::Cc,
        other => {
            eprintln!("predict_steps: leader must be lacc or cc, got '{other}'");
            return ExitCode::from(2);
        }
    };
    let Ok(passes) = passes.parse::<usize>() else {
        eprintln!("predict_steps: PASSES must be a whole number, got '{passes}'");
        return ExitCode::from(2);
    };
    let road = match long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))) {
        Ok(road) => Arc::new(road),
        Err(e) => {
            eprintln!("predict_steps: {e}");
            return ExitCode::FAILURE;
        }
    };
    let log = default_leader(&road, leader, 1);
    let obs = |i: usize| Observation {
        t: log.t[i],
        s: log.s[i],
        v: log.v[i],
    };
    let horizon = Horizon::default();
    let mut steps = 0usize;
    for _ in 0..passes {
        let mut p = match generalization::make_predictor(name, road.clone()) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("predict_steps: {e}");
                return ExitCode::from(2);
            }
        };
        for i in 0..TRAIN {
            p.observe(&obs(i));
        }
        for i in TRAIN..log.len() {
            p.observe(&obs(i));
            black_box(p.predict(&horizon));
            steps += 1;
        }
    }
    println!("{name} behind {leader:?}: {steps} steps after training");
    ExitCode::SUCCESS
}
