//! A predictor's free runs at chosen times against what the leader then did: NAME (as
//! `evaluate --predictor`) observes LOG (the `evaluate` format) on ROAD from its start, and at
//! each of TIMES (comma separated, seconds of the log) prints its prediction at +5 .. +150 s
//! next to the logged speed then (predicted / logged, m/s).
//!
//! ```sh
//! leadpredict zoo --out out/zoo
//! cargo run --release --example predict_at -- out/zoo/cc_hilly_mountain_1.csv \
//!     out/zoo/hilly_mountain.csv learned 1240,1280,1300
//! ```

use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

use leadpredict::evaluate::LeaderLog;
use leadpredict::generalization;
use leadpredict::predict::{Horizon, Observation};
use leadpredict::road::Road;

const LEADS_S: [usize; 9] = [5, 10, 20, 30, 45, 60, 90, 120, 150];

fn run(log: &str, road: &str, name: &str, times: &str) -> anyhow::Result<()> {
    let log = LeaderLog::load(Path::new(log))?;
    let road = Arc::new(Road::from_csv(road).map_err(|e| anyhow::anyhow!("{road}: {e}"))?);
    let mut predictor = generalization::make_predictor(name, road).map_err(anyhow::Error::msg)?;
    let times: Vec<f64> = times
        .split(',')
        .map(|t| {
            t.trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("TIMES: '{t}' is not a number of seconds"))
        })
        .collect::<anyhow::Result<_>>()?;
    let horizon = Horizon::default();
    // The log's own sample period, to find the logged speed a lead time later.
    let dt = if log.len() > 1 {
        log.t[1] - log.t[0]
    } else {
        1.0
    };
    for i in 0..log.len() {
        predictor.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
        if !times.iter().any(|&t| (t - log.t[i]).abs() < 0.5 * dt) {
            continue;
        }
        let run = predictor.predict(&horizon);
        print!("t {:.0} s, v {:.2} m/s |", log.t[i], log.v[i]);
        for lead in LEADS_S {
            let k = (lead as f64 / horizon.dt).round() as usize;
            let later = i + (lead as f64 / dt).round() as usize;
            if k < run.v.len() && later < log.len() {
                print!(" +{lead}: {:.2}/{:.2}", run.v[k], log.v[later]);
            }
        }
        println!();
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [log, road, name, times] = args.as_slice() else {
        eprintln!("usage: predict_at LOG ROAD NAME TIMES");
        return ExitCode::from(2);
    };
    match run(log, road, name, times) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("predict_at: {e:#}");
            ExitCode::FAILURE
        }
    }
}
