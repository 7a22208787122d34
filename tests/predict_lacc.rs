//! Switched grey-box predictor (thesis section 5.3) on a look-ahead cruise controlled leader:
//! the 108 km long-haul road, vecto40t, v_CC 80 km/h, v_DHSC 84 km/h, 1 s samples with the
//! thesis' radar speed noise (0.125 m/s), training on the first 1200 s. Scored with
//! [`evaluate_log`], exactly what `leadpredict evaluate` reports.

use std::sync::{Arc, OnceLock};

use leadpredict::control::{ControllerKind, SetSpeeds};
use leadpredict::evaluate::{evaluate_log, EvaluationReport, LeaderLog};
use leadpredict::predict::switched_greybox::StartRule;
use leadpredict::predict::{ConstantSpeed, Horizon, Observation, Predictor, SwitchedGreybox};
use leadpredict::road::Road;
use leadpredict::study::{default_leader, vecto40t_leader};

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

fn cc_log() -> &'static LeaderLog {
    static L: OnceLock<LeaderLog> = OnceLock::new();
    L.get_or_init(|| default_leader(&road(), ControllerKind::Cc, 11))
}

fn lacc_report() -> &'static EvaluationReport {
    static R: OnceLock<EvaluationReport> = OnceLock::new();
    R.get_or_init(|| {
        let mut p = SwitchedGreybox::new(road());
        let r = evaluate_log(lacc_log(), &mut p, TRAIN_S, 150.0).expect("evaluation");
        eprintln!("{r}");
        r
    })
}

fn observe_all(p: &mut dyn Predictor, log: &LeaderLog, until_s: f64) {
    for i in 0..log.len() {
        if log.t[i] >= until_s {
            break;
        }
        p.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
    }
}

/// What the MPC follower sees in `compare`: from the first sample on (training included), a
/// fresh 150 s prediction every second, scored at every horizon point against the true speed.
fn online_rmse(p: &mut dyn Predictor, log: &LeaderLog) -> f64 {
    let h = Horizon::default();
    let truth = log.reference();
    let (mut sq, mut n) = (0.0, 0usize);
    for i in 0..log.len() {
        p.observe(&Observation {
            t: log.t[i],
            s: log.s[i],
            v: log.v[i],
        });
        let traj = p.predict(&h);
        for (k, v) in traj.v.iter().enumerate() {
            // The log has one sample per second from t = 0.
            if let Some(y) = truth.get(i + k) {
                sq += (v - y).powi(2);
                n += 1;
            }
        }
    }
    (sq / n as f64).sqrt()
}

#[test]
fn thesis_mode_beats_constant_speed() {
    let tm = &lacc_report().thesis_mode;
    assert!(tm.trained_at_split, "trained after 1200 s of a hilly road");
    // The switched model must explain part of the LACC profiles; constant speed explains none
    // (NRMSE about 0).
    assert!(
        tm.rmse < 0.85 * tm.constant_rmse && tm.nrmse > 0.1,
        "RMSE {:.3} (constant {:.3}), NRMSE {:.3}",
        tm.rmse,
        tm.constant_rmse,
        tm.nrmse
    );
}

/// Thesis-mode figures (RMSE, NRMSE) for several radar-noise seeds: the single free run over
/// 3800 s carries any bias of the trained state to the end, so one seed alone is one draw.
fn thesis_mode_over_seeds() -> Vec<(f64, f64)> {
    (1..=8)
        .map(|seed| {
            let log = default_leader(&road(), ControllerKind::Lacc, seed);
            let mut p = SwitchedGreybox::new(road());
            let r = evaluate_log(&log, &mut p, TRAIN_S, 150.0).expect("evaluation");
            eprintln!(
                "seed {seed}: thesis mode RMSE {:.3}, NRMSE {:.3}",
                r.thesis_mode.rmse, r.thesis_mode.nrmse
            );
            (r.thesis_mode.rmse, r.thesis_mode.nrmse)
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
}

#[test]
fn thesis_mode_reaches_the_thesis_figures() {
    let runs = thesis_mode_over_seeds();
    // Thesis section 5.3.8: RMSE 0.39 m/s, NRMSE 55 % on the Scania LACC simulation; on every
    // draw of the noise.
    for (seed, &(rmse, nrmse)) in (1..).zip(&runs) {
        assert!(
            rmse <= 0.39 && nrmse >= 0.55,
            "seed {seed}: RMSE {rmse:.3}, NRMSE {nrmse:.3}"
        );
    }
    // Our aim (RMSE <= 0.25 m/s, NRMSE >= 0.70) on the typical draw.
    let rmse = median(runs.iter().map(|r| r.0).collect());
    let nrmse = median(runs.iter().map(|r| r.1).collect());
    assert!(
        rmse <= 0.25 && nrmse >= 0.70,
        "median RMSE {rmse:.3}, NRMSE {nrmse:.3}"
    );
}

#[test]
fn thesis_mode_beats_constant_speed_on_every_seed() {
    for seed in 1..=8 {
        let log = default_leader(&road(), ControllerKind::Lacc, seed);
        let mut p = SwitchedGreybox::new(road());
        let r = evaluate_log(&log, &mut p, TRAIN_S, 150.0).expect("evaluation");
        let mut c = ConstantSpeed::new();
        let rc = evaluate_log(&log, &mut c, TRAIN_S, 150.0).expect("evaluation");
        // Horizon mode, the figure the MPC uses: far below constant speed on every draw.
        assert!(
            r.horizon_mode.rmse_60_150 < 0.7 * rc.horizon_mode.rmse_60_150,
            "seed {seed}: {:.3} vs {:.3}",
            r.horizon_mode.rmse_60_150,
            rc.horizon_mode.rmse_60_150
        );
    }
}

#[test]
fn horizon_mode_60_to_150_s_is_30_percent_below_constant() {
    let hm = &lacc_report().horizon_mode;
    assert!(hm.trained_fraction > 0.99, "{}", hm.trained_fraction);
    assert!(
        hm.rmse_60_150 <= 0.7 * hm.constant_rmse_60_150,
        "60-150 s: {:.3} vs constant {:.3}",
        hm.rmse_60_150,
        hm.constant_rmse_60_150
    );
    // Short steps start from the filtered measurement: no worse than constant speed there.
    let five = hm.steps.iter().find(|s| s.step_s == 5.0).expect("5 s step");
    assert!(five.rmse <= five.constant_rmse, "{five:?}");
}

#[test]
fn online_from_the_first_sample_beats_constant_speed() {
    // The closed-loop comparison scores every prediction the MPC receives, training period
    // included: an untrusted model must fall back to constant speed, a trusted one must gain.
    let log = lacc_log();
    let g = online_rmse(&mut SwitchedGreybox::new(road()), log);
    let c = online_rmse(&mut ConstantSpeed::new(), log);
    eprintln!("online RMSE: switched_greybox {g:.3} m/s, constant {c:.3} m/s");
    assert!(g < 0.95 * c, "switched_greybox {g:.3} vs constant {c:.3}");
}

#[test]
fn learns_set_speeds_from_the_histograms() {
    let sp = SetSpeeds::default();
    let mut p = SwitchedGreybox::new(road());
    observe_all(&mut p, lacc_log(), f64::INFINITY);
    assert_set_speeds(&p, sp);
}

fn assert_set_speeds(p: &SwitchedGreybox, sp: SetSpeeds) {
    let m = *p.model().expect("model");
    // Kernel mode of level-road speeds: the CC holds v_CC within a few cm/s on level road and
    // the LACC's excursions around it are spread to both sides; 0.1 m/s is two 0.05 m/s bins.
    assert!(
        (m.v_cc - sp.v_cc).abs() < 0.1,
        "v_CC {} vs {}",
        m.v_cc,
        sp.v_cc
    );
    // v_DHSC from the top 10 %: the DHSC brake loop lets the speed overshoot by up to a few
    // tenths before it holds, so allow 0.25 m/s.
    assert!(
        (m.v_dhsc - sp.v_dhsc).abs() < 0.25,
        "v_DHSC {} vs {}",
        m.v_dhsc,
        sp.v_dhsc
    );
    assert!(m.v_dhsc > m.v_cc);
}

#[test]
fn set_speed_is_learned_not_assumed() {
    // Another tuning: 70 / 76 km/h. Nothing in the predictor knows the defaults.
    let sp = SetSpeeds {
        v_cc: 70.0 / 3.6,
        v_dhsc: 76.0 / 3.6,
    };
    let log = vecto40t_leader(&road(), ControllerKind::Lacc, sp, 5);
    let mut p = SwitchedGreybox::new(road());
    observe_all(&mut p, &log, f64::INFINITY);
    assert_set_speeds(&p, sp);
}

#[test]
fn a_leader_that_seldom_runs_at_full_load_is_predicted_as_well() {
    // 76.5 / 81.5 km/h: this 40 t truck holds its cruise speed up nearly every climb of the
    // road, so what the grey box sees below v_CC is mostly not full load. Its pooled full-load
    // fit once had the truck slow down up every 1 % climb; the self-check then distrusted the
    // grey box for most of the trip (trained 30 %, 60-150 s RMSE 1 % above constant speed).
    // Held to issue 11's generalization bar: 30 % below constant speed at 60-150 s.
    let sp = SetSpeeds {
        v_cc: 76.5 / 3.6,
        v_dhsc: 81.5 / 3.6,
    };
    let log = vecto40t_leader(&road(), ControllerKind::Lacc, sp, 11);
    let mut p = SwitchedGreybox::new(road());
    let r = evaluate_log(&log, &mut p, TRAIN_S, 150.0).expect("evaluation");
    let hm = &r.horizon_mode;
    assert!(hm.trained_fraction > 0.9, "{r}");
    assert!(
        hm.rmse_60_150 <= 0.7 * hm.constant_rmse_60_150,
        "60-150 s: {:.3} vs constant {:.3}",
        hm.rmse_60_150,
        hm.constant_rmse_60_150
    );
}

#[test]
fn cc_leader_is_learned_without_look_ahead() {
    let mut p = SwitchedGreybox::new(road());
    observe_all(&mut p, cc_log(), f64::INFINITY);
    let m = *p.model().expect("model");
    assert_eq!(m.rule, StartRule::None, "{m:?}");
    assert_eq!(p.estimates().controller, Some(ControllerKind::Cc));
    // A CC never coasts below v_CC before a downhill: at most noise makes a dip-like profile.
    let (with_dip, without_dip) = p.lookahead_evidence();
    assert!(with_dip * 5 <= without_dip, "{with_dip} vs {without_dip}");
}

#[test]
fn lacc_leader_is_learned_with_look_ahead() {
    let mut p = SwitchedGreybox::new(road());
    observe_all(&mut p, lacc_log(), TRAIN_S);
    assert!(p.is_trained());
    let m = *p.model().expect("model");
    assert_ne!(m.rule, StartRule::None, "{m:?}");
    assert_eq!(p.estimates().controller, Some(ControllerKind::Lacc));
}
