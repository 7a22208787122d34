//! A deterministic driver for the instruction count of one MPC step (wall time is noisy on a
//! shared machine; `valgrind --tool=callgrind` counts are not). `record` writes the instance set
//! of the `mpc` benchmark (every solve of the plain formulation's closed loop on the hilly road,
//! behind the CC leader as the benchmark, or behind an LACC leader as a second set); `solve`
//! solves every instance once with the default MPC configuration and writes, per instance, the
//! iterations and the first planned forces, so that two builds can be compared digit by digit;
//! `check` compares the stage-wise optimum with clarabel's full problem solved to 1e-8 on every
//! instance (as the benchmark does).
//!
//! ```sh
//! cargo run --release --example mpc_steps -- record cc target/mpc_cc.json
//! valgrind --tool=callgrind --toggle-collect='*MpcQp*solve*' \
//!     target/release/examples/mpc_steps solve target/mpc_cc.json target/mpc_cc_plans.csv
//! ```

use std::io::Write;
use std::sync::Arc;

use leadpredict::control::{LookAheadCruiseControl, SetSpeeds};
use leadpredict::mpc::{MpcConfig, MpcFollower, MpcQp, QpInstance};
use leadpredict::predict::PerfectInformation;
use leadpredict::road::Road;
use leadpredict::sensor::SensorConfig;
use leadpredict::sim::{run_follower, Clock};
use leadpredict::vehicle::presets;

#[path = "../tests/support/hills.rs"]
mod hills;

fn record(leader: &str, out: &str) {
    let road = Arc::new(hills::hilly_road());
    let clock = Clock {
        dt: 0.1,
        duration_s: 1200.0,
        distance_m: road.length() - 500.0,
    };
    let lead = match leader {
        "cc" => hills::cc_leader(&road, &clock),
        "lacc" => {
            let mut lacc = LookAheadCruiseControl::new(SetSpeeds::default());
            hills::leader_run(&road, &mut lacc, &clock)
        }
        other => panic!("leader {other}: cc or lacc"),
    };
    // As the benchmark: the plain formulation's closed loop gives the instances.
    let cfg = MpcConfig::full_resolution();
    let predictor = Box::new(PerfectInformation::new(Arc::new(lead.truth())));
    let mut mpc = MpcFollower::new(cfg, predictor, Arc::clone(&road), &presets::vecto40t());
    mpc.qp_mut().set_stagewise_first(false);
    mpc.record_instances(true);
    let start = hills::follower_start();
    run_follower(
        &road,
        &lead,
        &start,
        &mut mpc,
        &SensorConfig::default(),
        7,
        &clock,
    );
    let instances = mpc.take_instances();
    std::fs::write(
        out,
        serde_json::to_string(&instances).expect("serialisable"),
    )
    .expect("writable");
    eprintln!("{} instances to {out}", instances.len());
}

fn solve(input: &str, out: &str) {
    let text = std::fs::read_to_string(input).expect("readable");
    let instances: Vec<QpInstance> = serde_json::from_str(&text).expect("instances");
    let road: Road = hills::hilly_road();
    let cfg = MpcConfig::default();
    let mut qp = MpcQp::new(cfg.grid(), cfg.qp_settings(), presets::vecto40t());
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).expect("writable"));
    writeln!(f, "k,status,iterations,fallback,traction_n,brake_n,v1").expect("write");
    let (mut iterations, mut fallbacks) = (0u64, 0usize);
    for (k, inst) in instances.iter().enumerate() {
        let r = qp.solve(inst, &road);
        iterations += u64::from(r.iterations);
        fallbacks += usize::from(r.fallback);
        let (fp, br, v1) = r.plan.as_ref().map_or((f64::NAN, f64::NAN, f64::NAN), |p| {
            (p.traction_n[0], p.brake_n[0], p.v[1])
        });
        writeln!(
            f,
            "{k},{:?},{},{},{fp:e},{br:e},{v1:e}",
            r.status, r.iterations, r.fallback
        )
        .expect("write");
    }
    eprintln!(
        "{} instances, {:.2} iterations per solve, {fallbacks} clarabel fallbacks",
        instances.len(),
        iterations as f64 / instances.len() as f64
    );
}

fn check(input: &str) {
    let text = std::fs::read_to_string(input).expect("readable");
    let instances: Vec<QpInstance> = serde_json::from_str(&text).expect("instances");
    let road: Road = hills::hilly_road();
    let reference = MpcConfig {
        tolerance: 1e-8,
        refine_kkt: true,
        ..MpcConfig::default()
    };
    let mut qp = MpcQp::new(
        reference.grid(),
        reference.qp_settings(),
        presets::vecto40t(),
    );
    let (mut obj, mut con, mut unchecked) = (0.0f64, 0.0f64, 0usize);
    for inst in &instances {
        match qp.cross_check(inst, &road) {
            Some(c) => {
                obj = obj.max(c.objective_rel);
                con = con.max(c.constraint);
            }
            None => unchecked += 1,
        }
    }
    eprintln!(
        "{} instances: worst objective {obj:.2e} relative, worst constraint {con:.2e}, \
         {unchecked} left to clarabel",
        instances.len()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["record", leader, out] => record(leader, out),
        ["solve", input, out] => solve(input, out),
        ["check", input] => check(input),
        _ => {
            eprintln!(
                "usage: mpc_steps record cc|lacc OUT.json | solve IN.json OUT.csv | check IN.json"
            );
            std::process::exit(2);
        }
    }
}
