//! One observe + one 150 s prediction per iteration (target <= 50 us; `auto` runs every
//! candidate and mixes them), for each learning
//! predictor behind the leader it is made for, trained first on the leader's first 1200 s of the
//! long-haul scenario and then stepped through the rest of the drive in order (at its end a
//! freshly trained predictor starts again, untimed). Refits (about every minute once trained)
//! fall into some iterations and are included in the mean.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use leadpredict::control::ControllerKind;
use leadpredict::evaluate::LeaderLog;
use leadpredict::generalization;
use leadpredict::predict::{Horizon, Observation, Predictor};
use leadpredict::road::Road;
use leadpredict::study::{default_leader, long_haul_road};
use leadpredict::sysid::stats;

const TRAIN: usize = 1200;

fn obs(log: &LeaderLog, i: usize) -> Observation {
    Observation {
        t: log.t[i],
        s: log.s[i],
        v: log.v[i],
    }
}

/// `NAME+prior` is NAME as a follower of our 40 t truck builds it, with the truck prior in the
/// mix (SUMO and scenario files build `auto` so); its look-ahead model's re-simulations (every
/// 10 s or on drift) land in some steps, like refits.
fn trained(name: &str, road: &Arc<Road>, log: &LeaderLog) -> Box<dyn Predictor> {
    let mut p = generalization::make_predictor(name, road.clone()).unwrap();
    for i in 0..TRAIN {
        p.observe(&obs(log, i));
    }
    p
}

/// Times every step of one pass over the test period: the median is the common step, the p99
/// and the mean show the refits.
fn per_step_summary(
    name: &str,
    leader: ControllerKind,
    road: &Arc<Road>,
    log: &LeaderLog,
    horizon: &Horizon,
) {
    let mut p = trained(name, road, log);
    let us: Vec<f64> = (TRAIN..log.len())
        .map(|i| {
            let started = Instant::now();
            p.observe(&obs(log, i));
            black_box(p.predict(horizon));
            started.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    let mean = us.iter().sum::<f64>() / us.len() as f64;
    println!(
        "{name} behind {leader:?}: {} steps, median {:.1} us, p99 {:.1} us, mean {:.1} us",
        us.len(),
        stats::median(&us),
        stats::p99(&us),
        mean
    );
}

fn observe_and_predict(c: &mut Criterion) {
    let road = Arc::new(long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap());
    let horizon = Horizon::default();
    for (name, leader) in [
        ("switched_arx", ControllerKind::Cc),
        ("switched_greybox", ControllerKind::Lacc),
        ("learned", ControllerKind::Lacc),
        // `auto` (the default) is the ensemble, which runs every candidate; `classifier` two;
        // `pooled` is `auto` without its per-context scores.
        ("classifier", ControllerKind::Lacc),
        ("auto", ControllerKind::Lacc),
        ("auto+prior", ControllerKind::Lacc),
        ("auto+prior", ControllerKind::Cc),
        ("ensemble", ControllerKind::Lacc),
        ("pooled", ControllerKind::Lacc),
    ] {
        let log = default_leader(&road, leader, 1);
        per_step_summary(name, leader, &road, &log, &horizon);
        let mut p = trained(name, &road, &log);
        let mut i = TRAIN;
        c.bench_function(
            &format!("{name} behind {leader:?} observe + predict 150 s"),
            |b| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        if i == log.len() {
                            p = trained(name, &road, &log);
                            i = TRAIN;
                        }
                        let started = Instant::now();
                        p.observe(&obs(&log, i));
                        black_box(p.predict(&horizon));
                        total += started.elapsed();
                        i += 1;
                    }
                    total
                })
            },
        );
    }
}

criterion_group!(benches, observe_and_predict);
criterion_main!(benches);
