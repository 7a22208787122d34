//! One observe + one 150 s prediction per iteration, on a predictor trained on a CC leader of
//! the long-haul scenario (target <= 50 us). Refits (every 60 samples once trained) are included in the
//! mean; the median shows the common case.

use std::path::Path;
use std::sync::Arc;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use leadpredict::control::ControllerKind;
use leadpredict::predict::{Horizon, Observation, Predictor, SwitchedArx};
use leadpredict::study::{default_leader, long_haul_road};

fn observe_and_predict(c: &mut Criterion) {
    let road = Arc::new(long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap());
    let log = default_leader(&road, ControllerKind::Cc, 1);
    let mut p = SwitchedArx::new(road.clone());
    for i in 0..1200 {
        p.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
    }
    assert!(p.is_trained());
    let horizon = Horizon::default();
    let mut k = 0usize;
    c.bench_function("switched_arx observe + predict 150 s", |b| {
        b.iter(|| {
            let i = 1200 + k % (log.len() - 1200);
            p.observe(&Observation {
                t: 1200.0 + k as f64,
                s: log.s[i],
                v: log.v[i],
            });
            k += 1;
            black_box(p.predict(&horizon))
        })
    });
    c.bench_function("switched_arx predict 150 s only", |b| {
        b.iter(|| black_box(p.predict(&horizon)))
    });
}

criterion_group!(benches, observe_and_predict);
criterion_main!(benches);
