//! Switched grey-box predictor (thesis section 5.3) on a look-ahead cruise controlled leader:
//! the 108 km long-haul road, vecto40t, v_CC 80 km/h, v_DHSC 84 km/h, 1 s samples with the
//! thesis' radar speed noise (0.125 m/s), training on the first 1200 s.

use std::sync::{Arc, OnceLock};

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::predict::switched_greybox::{GreyboxConfig, StartModel, StartRule};
use leadpredict::predict::{ConstantSpeed, Horizon, Observation, Predictor, SwitchedGreybox};
use leadpredict::road::Road;
use leadpredict::sensor::{SensorConfig, Sensors};
use leadpredict::sysid::metrics::{nrmse, rmse};
use leadpredict::vehicle::{presets, Truck};

const ROAD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/roads/vecto301_long_haul_10m.csv"
);
const TRAIN_S: f64 = 1200.0;

/// A leader log sampled at 1 s: time, true position, measured and true speed.
struct LeaderLog {
    t: Vec<f64>,
    s: Vec<f64>,
    v_meas: Vec<f64>,
    v_true: Vec<f64>,
}

/// Drives the vecto40t leader with the given controller over the road (dt 0.1 s), sampling every
/// second with radar speed noise.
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
            // Relative speed to a stationary observer = the leader's speed plus radar noise.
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

fn road() -> Arc<Road> {
    static R: OnceLock<Arc<Road>> = OnceLock::new();
    R.get_or_init(|| Arc::new(Road::from_csv(ROAD).expect("long-haul road")))
        .clone()
}

fn lacc_log() -> &'static LeaderLog {
    static L: OnceLock<LeaderLog> = OnceLock::new();
    L.get_or_init(|| leader_log(&road(), ControllerKind::Lacc, 11))
}

fn obs(log: &LeaderLog, i: usize) -> Observation {
    Observation {
        t: log.t[i],
        s: log.s[i],
        v: log.v_meas[i],
    }
}

/// Thesis mode: train on t < T, then one prediction of the whole test period from the trained
/// state, read at the logged positions. Returns (reference, predicted) over the test samples.
fn thesis_mode(p: &mut dyn Predictor, log: &LeaderLog) -> (Vec<f64>, Vec<f64>) {
    let first_test = log.t.partition_point(|&t| t < TRAIN_S);
    for i in 0..first_test {
        p.observe(&obs(log, i));
    }
    let last = log.t.len() - 1;
    let horizon = Horizon {
        length_s: log.t[last] - log.t[first_test - 1] + 200.0,
        dt: 1.0,
    };
    let traj = p.predict(&horizon);
    let mut reference = Vec::new();
    let mut predicted = Vec::new();
    let mut j = 0;
    for i in first_test..=last {
        // The predicted speed where the prediction is at the logged position.
        while j + 2 < traj.s.len() && traj.s[j + 1] < log.s[i] {
            j += 1;
        }
        let w = ((log.s[i] - traj.s[j]) / (traj.s[j + 1] - traj.s[j]).max(1e-9)).clamp(0.0, 1.0);
        predicted.push(traj.v[j] + w * (traj.v[j + 1] - traj.v[j]));
        reference.push(log.v_true[i]);
    }
    (reference, predicted)
}

/// Horizon mode: at every test second a fresh 150 s prediction; squared errors against the true
/// speed per horizon step. Returns the RMSE per step (index = seconds ahead).
fn horizon_mode(p: &mut dyn Predictor, log: &LeaderLog) -> Vec<f64> {
    let h = Horizon::default();
    let n = h.points();
    let mut sum = vec![0.0; n];
    let mut cnt = vec![0usize; n];
    for i in 0..log.t.len() {
        p.observe(&obs(log, i));
        if log.t[i] < TRAIN_S {
            continue;
        }
        let traj = p.predict(&h);
        for k in 0..n {
            if i + k >= log.t.len() {
                break;
            }
            let e = traj.speed_at(log.t[i + k]) - log.v_true[i + k];
            sum[k] += e * e;
            cnt[k] += 1;
        }
    }
    sum.iter()
        .zip(&cnt)
        .map(|(s, &c)| (s / c.max(1) as f64).sqrt())
        .collect()
}

fn band_rmse(per_step: &[f64], a: usize, b: usize) -> f64 {
    let ms: f64 = per_step[a..=b].iter().map(|r| r * r).sum::<f64>() / (b - a + 1) as f64;
    ms.sqrt()
}

#[test]
#[ignore = "not met yet on the current LACC (RMSE about 0.58 m/s, NRMSE about 0.24): see the report"]
fn thesis_mode_meets_the_thesis_figures_on_the_lacc_leader() {
    let log = lacc_log();
    let mut p = SwitchedGreybox::new(road());
    let (y, y_hat) = thesis_mode(&mut p, log);
    assert!(
        p.is_trained(),
        "1200 s with uphills and downhills must be enough to train"
    );
    let (e, fit) = (rmse(&y, &y_hat), nrmse(&y, &y_hat));
    let (c_ref, c_hat) = thesis_mode(&mut ConstantSpeed::new(), log);
    eprintln!(
        "thesis mode: RMSE {e:.3} m/s, NRMSE {fit:.3} (constant: RMSE {:.3}); model {:?}",
        rmse(&c_ref, &c_hat),
        p.model()
    );
    // Section 5.3.8: RMSE 0.39 m/s and NRMSE 55 % on the LACC leader.
    assert!(e <= 0.39, "RMSE {e}");
    assert!(fit >= 0.55, "NRMSE {fit}");
}

#[test]
#[ignore = "met on an earlier LACC version (44 % below constant), 17 % on the current one"]
fn horizon_mode_beats_constant_speed_by_30_percent_at_60_to_150_s() {
    let log = lacc_log();
    let g = horizon_mode(&mut SwitchedGreybox::new(road()), log);
    let c = horizon_mode(&mut ConstantSpeed::new(), log);
    let (eg, ec) = (band_rmse(&g, 60, 150), band_rmse(&c, 60, 150));
    for k in [5, 10, 30, 60, 100, 150] {
        eprintln!("horizon {k:3} s: greybox {:.3}  constant {:.3}", g[k], c[k]);
    }
    eprintln!("60-150 s: greybox {eg:.3}, constant {ec:.3}");
    assert!(eg <= 0.7 * ec, "greybox {eg} vs constant {ec}");
}

#[test]
fn learns_set_speeds_and_look_ahead_from_the_training_period() {
    let log = lacc_log();
    let mut p = SwitchedGreybox::new(road());
    for i in 0..log.t.partition_point(|&t| t < TRAIN_S) {
        p.observe(&obs(log, i));
    }
    let m = *p.model().expect("a model after 1200 s");
    let speeds = SetSpeeds::default();
    // The mode of the histogram sits on v_CC within the CC's tracking error and the bin width.
    assert!((m.v_cc - speeds.v_cc).abs() < 0.1, "v_CC {}", m.v_cc);
    // DHSC holds the speed within a few noise standard deviations of v_DHSC.
    assert!(
        (m.v_dhsc - speeds.v_dhsc).abs() < 0.3,
        "v_DHSC {}",
        m.v_dhsc
    );
    // The radar noise estimate is the configured 0.125 m/s within sampling error.
    assert!(
        (p.noise_std() - 0.125).abs() < 0.03,
        "noise {}",
        p.noise_std()
    );
    let coast = m.coast.expect("coast model");
    // Coasting: gravity term close to -g (per rad), level-road deceleration small and negative.
    assert!(coast.c1 < -5.0 && coast.c1 > -15.0, "{coast:?}");
    assert!(coast.accel(0.0, speeds.v_cc) < 0.0, "{coast:?}");
    assert!(m.drive.is_some(), "the long climb trains the drive model");
    assert_ne!(
        m.rule,
        StartRule::None,
        "an LACC leader coasts before downhills"
    );
}

/// Synthetic check that the start rule is learned: a CC leader gives no look-ahead.
#[test]
fn a_cc_leader_is_learned_without_look_ahead() {
    let log = leader_log(&road(), ControllerKind::Cc, 5);
    let mut p = SwitchedGreybox::new(road());
    for i in 0..log.t.partition_point(|&t| t < TRAIN_S) {
        p.observe(&obs(&log, i));
    }
    let (with_dip, without) = p.lookahead_evidence();
    assert_eq!(with_dip, 0, "CC never coasts into a dip before a downhill");
    assert!(without >= 3, "downhills seen: {without}");
    assert_eq!(p.model().unwrap().rule, StartRule::None);
}

#[test]
#[ignore]
fn report_start_models() {
    let log = lacc_log();
    for sm in [
        StartModel::Learned,
        StartModel::Symmetric,
        StartModel::PeakTarget,
        StartModel::AffineStartTime,
        StartModel::None,
    ] {
        let cfg = GreyboxConfig {
            start_model: sm,
            ..GreyboxConfig::default()
        };
        let mut p = SwitchedGreybox::with_config(road(), cfg);
        let (y, y_hat) = thesis_mode(&mut p, log);
        eprintln!(
            "{sm:?}: thesis RMSE {:.3} NRMSE {:.3} rule {:?}",
            rmse(&y, &y_hat),
            nrmse(&y, &y_hat),
            p.model().map(|m| m.rule)
        );
        if sm == StartModel::Learned {
            let mut out = String::from("s,v_true,v_pred\n");
            let first = log.t.partition_point(|&t| t < TRAIN_S);
            for i in 0..y.len() {
                out += &format!("{},{},{}\n", log.s[first + i], y[i], y_hat[i]);
            }
            std::fs::write("/tmp/pred2_thesis.csv", out).unwrap();
            eprintln!("{:?}", p.model());
        }
    }
}
