//! Switched grey-box predictor (thesis section 5.3) on a look-ahead cruise controlled leader:
//! the 108 km long-haul road, vecto40t, v_CC 80 km/h, v_DHSC 84 km/h, 1 s samples with the
//! thesis' radar speed noise (0.125 m/s), training on the first 1200 s. Scored with
//! [`evaluate_log`], exactly what `leadpredict evaluate` reports.

use std::sync::{Arc, OnceLock};

use leadpredict::control::{ControllerKind, SetSpeeds};
use leadpredict::evaluate::{evaluate_log, EvaluationReport, LeaderLog};
use leadpredict::predict::{Observation, Predictor, SwitchedGreybox};
use leadpredict::road::Road;
use leadpredict::study::default_leader;

const ROAD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/roads/vecto301_long_haul_10m.csv"
);
const TRAIN_S: f64 = 1200.0;

fn road() -> Arc<Road> {
    static R: OnceLock<Arc<Road>> = OnceLock::new();
    R.get_or_init(|| Arc::new(Road::from_csv(ROAD).expect("long-haul road")))
        .clone()
}

fn lacc_log() -> &'static LeaderLog {
    static L: OnceLock<LeaderLog> = OnceLock::new();
    L.get_or_init(|| default_leader(&road(), ControllerKind::Lacc, 11))
}

fn report(p: &mut dyn Predictor, log: &LeaderLog) -> EvaluationReport {
    evaluate_log(log, p, TRAIN_S, 150.0).expect("evaluation")
}

#[test]
#[ignore]
fn diag_dump() {
    let log = lacc_log();
    log.write_csv(std::path::Path::new("/tmp/pred3/lacc.csv"))
        .unwrap();
    let mut p = SwitchedGreybox::new(road());
    let r = report(&mut p, log);
    eprintln!("{r}");
    let (t, y, yh) = r.series.clone().unwrap();
    let mut out = String::from("t,v_true,v_pred\n");
    for i in 0..t.len() {
        out += &format!("{},{},{}\n", t[i], y[i], yh[i]);
    }
    std::fs::write("/tmp/pred3/thesis.csv", out).unwrap();
    eprintln!("{:?}", p.model());
    let _ = (
        SetSpeeds::default(),
        Observation {
            t: 0.0,
            s: 0.0,
            v: 0.0,
        },
    );
}
