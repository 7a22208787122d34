//! Acceptance of the CC predictors on the 108 km long-haul scenario (CC leader, vecto40t,
//! 80/84 km/h, 1 s log with 0.125 m/s radar speed noise), training on the first 1200 s.

use std::path::Path;
use std::sync::Arc;

use leadpredict::control::ControllerKind;
use leadpredict::evaluate::evaluate_log;
use leadpredict::predict::switched_arx::SwitchedArxConfig;
use leadpredict::predict::{ArxPredictor, SwitchedArx};
use leadpredict::study::{default_leader, long_haul_road};

#[test]
fn explore() {
    let road = Arc::new(long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap());
    let log = default_leader(&road, ControllerKind::Cc, 1);
    println!("log {} samples, t_end {}", log.len(), log.t.last().unwrap());
    let mut arx = ArxPredictor::new(road.clone());
    let r = evaluate_log(&log, &mut arx, 1200.0, 150.0).unwrap();
    println!("{r}");
    let mut th = SwitchedArx::with_config(road.clone(), SwitchedArxConfig::thesis());
    let r = evaluate_log(&log, &mut th, 1200.0, 150.0).unwrap();
    println!("{r}");
    let mut sw = SwitchedArx::new(road.clone());
    let r = evaluate_log(&log, &mut sw, 1200.0, 150.0).unwrap();
    println!("{r}");
    let (t, rf, p) = r.series.clone().unwrap();
    let mut out = String::new();
    for i in 0..t.len() { out.push_str(&format!("{},{},{}\n", t[i], rf[i], p[i])); }
    std::fs::write("/tmp/pred1_series.csv", out).unwrap();
    println!("{:?}", sw.model());
}

#[test]
fn dump() {
    let road = Arc::new(long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap());
    let log = default_leader(&road, ControllerKind::Cc, 1);
    log.write_csv(Path::new("/tmp/pred1_cc.csv")).unwrap();
}

#[test]
fn split_model() {
    use leadpredict::predict::{Observation, Predictor};
    let road = Arc::new(long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap());
    let log = default_leader(&road, ControllerKind::Cc, 1);
    let mut sw = SwitchedArx::new(road.clone());
    for i in 0..1200 {
        sw.observe(&Observation { t: log.t[i], s: log.s[i], v: log.v[i] });
        if i % 100 == 99 { println!("{i} trained {} {:?}", sw.is_trained(), sw.model().map(|m| (m.v_cc, m.sigma_cc, m.alpha_d, m.alpha_u, m.down.as_ref().map(|a| a.spectral_radius()), m.up.as_ref().map(|a| a.spectral_radius())))); }
    }
}
