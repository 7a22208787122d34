//! Switched grey-box predictor (thesis section 5.3) on a look-ahead cruise controlled leader.

use std::sync::Arc;

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::road::Road;
use leadpredict::sensor::{SensorConfig, Sensors};
use leadpredict::vehicle::{presets, Truck};

const ROAD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/roads/vecto301_long_haul_10m.csv"
);

/// One leader log sampled at 1 s: time, true position, measured speed, true speed.
struct LeaderLog {
    t: Vec<f64>,
    s: Vec<f64>,
    v_meas: Vec<f64>,
    v_true: Vec<f64>,
}

/// Drives the vecto40t leader with the given controller over the whole road (dt 0.1 s), sampling
/// every second with the thesis' radar speed noise (0.125 m/s).
fn leader_log(road: &Road, kind: ControllerKind, seed: u64) -> LeaderLog {
    let speeds = SetSpeeds::default();
    let mut ctrl = control::make(kind, speeds);
    let mut truck = Truck::new(presets::vecto40t(), road.start(), speeds.v_cc);
    let mut sensors = Sensors::new(SensorConfig::default(), seed);
    let dt = 0.1;
    let mut log = LeaderLog {
        t: vec![],
        s: vec![],
        v_meas: vec![],
        v_true: vec![],
    };
    let mut k: u64 = 0;
    while truck.s < road.end() - 50.0 {
        if k % 10 == 0 {
            let t = k as f64 * dt;
            let r = sensors.radar(t, 1.0, Some((50.0, truck.v)));
            log.t.push(t);
            log.s.push(truck.s);
            log.v_meas.push(r.relative_speed_mps);
            log.v_true.push(truck.v);
        }
        let cmd = ctrl.command(&truck, road, k as f64 * dt, dt);
        truck.step(road, &cmd, dt);
        k += 1;
    }
    log
}

#[test]
#[ignore]
fn dump_logs() {
    let road = Arc::new(Road::from_csv(ROAD).unwrap());
    for (kind, name) in [(ControllerKind::Cc, "cc"), (ControllerKind::Lacc, "lacc")] {
        let log = leader_log(&road, kind, 1);
        let mut out = String::from("t_s,position_m,speed_mps,true_speed_mps,angle\n");
        for i in 0..log.t.len() {
            out += &format!(
                "{},{},{},{},{}\n",
                log.t[i],
                log.s[i],
                log.v_meas[i],
                log.v_true[i],
                road.angle(log.s[i])
            );
        }
        std::fs::write(format!("/tmp/pred2_{name}.csv"), out).unwrap();
    }
}
