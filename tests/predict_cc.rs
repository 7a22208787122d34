//! Acceptance of the CC predictors on the 108 km long-haul scenario (CC leader, vecto40t,
//! 80/84 km/h, 1 s log with 0.125 m/s radar speed noise), training on the first 1200 s.

use std::path::Path;
use std::sync::Arc;

use leadpredict::control::ControllerKind;
use leadpredict::evaluate::{evaluate_log, LeaderLog};
use leadpredict::predict::switched_arx::SwitchedArxConfig;
use leadpredict::predict::{
    self, ArxPredictor, ConstantSpeed, Horizon, Observation, Predictor, SwitchedArx,
};
use leadpredict::road::Road;
use leadpredict::study::{default_leader, long_haul_road};

fn road() -> Arc<Road> {
    Arc::new(long_haul_road(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap())
}

fn cc_log(road: &Road) -> LeaderLog {
    default_leader(road, ControllerKind::Cc, 1)
}

#[test]
fn switched_arx_meets_the_thesis_figures_on_the_cc_leader() {
    let road = road();
    let log = cc_log(&road);
    let mut sw = SwitchedArx::new(road.clone());
    let s = evaluate_log(&log, &mut sw, 1200.0, 150.0).unwrap();
    let mut arx = ArxPredictor::new(road.clone());
    let a = evaluate_log(&log, &mut arx, 1200.0, 150.0).unwrap();
    println!("{s}\n{a}");
    assert!(s.thesis_mode.trained_at_split);
    // Thesis section 5.2.4: NRMSE 73 % with DHSC modelling.
    assert!(
        s.thesis_mode.nrmse >= 0.73,
        "switched_arx NRMSE {}",
        s.thesis_mode.nrmse
    );
    assert!(
        s.thesis_mode.nrmse > a.thesis_mode.nrmse,
        "arx NRMSE {}",
        a.thesis_mode.nrmse
    );
    // Horizon mode: at least 30 % below constant speed over 60-150 s.
    let h = &s.horizon_mode;
    assert!(
        h.rmse_60_150 <= 0.7 * h.constant_rmse_60_150,
        "{} vs {}",
        h.rmse_60_150,
        h.constant_rmse_60_150
    );
}

#[test]
fn thesis_variant_and_set_speed_estimates() {
    let road = road();
    let log = cc_log(&road);
    let mut sw = SwitchedArx::new(road.clone());
    for i in log
        .t
        .iter()
        .take_while(|&&t| t < 1200.0)
        .enumerate()
        .map(|(i, _)| i)
    {
        sw.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
    }
    let m = sw.model().expect("trained in 1200 s");
    // Hundreds of level samples with 0.125 m/s noise: the set speed to a few cm/s; the DHSC
    // plateau within its control error (the brake loop overshoots by a few tenths at onset).
    assert!((m.v_cc - 80.0 / 3.6).abs() < 0.05, "v_cc {}", m.v_cc);
    assert!((m.v_dhsc - 84.0 / 3.6).abs() < 0.2, "v_dhsc {}", m.v_dhsc);
    // Thresholds outside the conservative level interval of (5.4)-(5.5) and below the
    // steepest grades a loaded truck holds speed on (about 4 %).
    let (ad, au) = (m.alpha_d.unwrap(), m.alpha_u.unwrap());
    assert!(
        (-0.04..=-0.0106).contains(&ad) && (0.0047..0.04).contains(&au),
        "{m:?}"
    );
    // The thesis method runs and beats constant speed on the long horizon.
    let mut th = SwitchedArx::with_config(road.clone(), SwitchedArxConfig::thesis());
    let r = evaluate_log(&log, &mut th, 1200.0, 150.0).unwrap();
    println!("{r}");
    assert!(r.horizon_mode.rmse_60_150 < r.horizon_mode.constant_rmse_60_150);
}

#[test]
fn falls_back_to_constant_speed_until_trained_and_integrates_along_the_road() {
    let road = road();
    let log = cc_log(&road);
    let mut sw = SwitchedArx::new(road.clone());
    let h = Horizon::default();
    for i in 0..30 {
        sw.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
    }
    assert!(!sw.is_trained());
    let last = Observation {
        t: log.t[29],
        s: log.s[29],
        v: log.v[29],
    };
    assert_eq!(sw.predict(&h), ConstantSpeed::from_observation(&last, &h));
    for i in 30..2000 {
        sw.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
    }
    assert!(sw.is_trained());
    let p = sw.predict(&h);
    assert_eq!(p.len(), h.points());
    assert_eq!(p.t[0], log.t[1999]);
    assert_eq!(p.s[0], log.s[1999]);
    for k in 1..p.len() {
        let ds = 0.5 * (p.v[k - 1] + p.v[k]) * h.dt;
        assert!((p.s[k] - p.s[k - 1] - ds).abs() < 1e-9);
    }
    // A horizon on a finer grid gives the same trajectory where the grids meet.
    let fine = sw.predict(&Horizon {
        length_s: 150.0,
        dt: 0.5,
    });
    assert!((fine.speed_at(p.t[100]) - p.v[100]).abs() < 1e-9);
}

#[test]
fn memory_stays_bounded_on_long_drives_with_any_sample_rate() {
    let road = road();
    let log = cc_log(&road);
    let cfg = SwitchedArxConfig {
        capacity: 1500,
        ..Default::default()
    };
    let mut sw = SwitchedArx::with_config(road.clone(), cfg);
    // The log played three times at 10 Hz (interpolated), time continuing: 4 h of observations.
    let mut t = 0.0;
    for _ in 0..3 {
        for i in 1..log.len() {
            for j in 0..10 {
                let w = j as f64 / 10.0;
                let s = log.s[i - 1] + w * (log.s[i] - log.s[i - 1]);
                let v = log.v[i - 1] + w * (log.v[i] - log.v[i - 1]);
                sw.observe(&Observation {
                    t,
                    s: s.min(road.end()),
                    v,
                });
                t += 0.1;
            }
        }
    }
    assert!(sw.stored_samples() <= 1500);
    assert!(sw.is_trained());
}

#[test]
fn factory_knows_the_names_and_rejects_others() {
    let road = road();
    // Each predictor carries the name it was asked for, also `contextual`, which is `auto` under
    // its name from before session 17, and `pooled`, the default before.
    for name in predict::PREDICTOR_NAMES {
        assert_eq!(predict::make(name, road.clone()).unwrap().name(), name);
    }
    let err = predict::make("kalman", road).err().unwrap();
    assert!(
        err.contains("kalman") && err.contains("switched_arx") && err.contains("constant"),
        "{err}"
    );
}
