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
    println!("{:?}", sw.model());
}
