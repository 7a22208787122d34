//! Drafting in the closed loop: a 40 t truck following a 40 t truck at 10 m on a flat road at
//! 80 km/h saves the fuel Alam et al. (ITSC 2010) measured, 4.7-7.7 % vs driving alone; the
//! leader gains from its follower.

use std::path::Path;

use leadpredict::control::{CruiseControl, SetSpeeds};
use leadpredict::follow::GapAcc;
use leadpredict::road::RoadBuilder;
use leadpredict::scenario::{FollowerKind, Scenario};
use leadpredict::sensor::SensorConfig;
use leadpredict::sim::LeaderGain;
use leadpredict::sim::{run_follower, run_leader, Clock, FollowerStart};
use leadpredict::vehicle::drafting;
use leadpredict::vehicle::{presets, Drafting};

const V0: f64 = 80.0 / 3.6;
const GAP_M: f64 = 10.0;

/// Follower fuel per distance [g/m] at 10 m behind a cruise-controlled leader.
fn follower_fuel_per_m(drafting: Option<Drafting>) -> f64 {
    let road = RoadBuilder::new("flat", 10.0).flat(25_000.0).build();
    let clock = Clock {
        dt: 0.1,
        duration_s: 3600.0,
        distance_m: 20_000.0,
    };
    let mut cc = CruiseControl::new(SetSpeeds::default());
    let leader = run_leader(
        &road,
        presets::vecto40t(),
        &mut cc,
        100.0,
        V0,
        &clock,
        |_| {},
    );
    let start = FollowerStart {
        params: presets::vecto40t(),
        gap_m: GAP_M,
        v0: V0,
        control_dt: 0.1,
        drafting,
    };
    let mut acc = GapAcc::new(GAP_M, V0);
    let run = run_follower(
        &road,
        &leader,
        &start,
        &mut acc,
        &SensorConfig::default(),
        3,
        &clock,
    );
    assert_eq!(run.totals.collisions, 0);
    assert!(
        (run.totals.mean_gap_m - GAP_M).abs() < 1.0,
        "mean gap {}",
        run.totals.mean_gap_m
    );
    run.totals.totals.fuel_kg * 1000.0 / run.totals.totals.distance_m
}

#[test]
fn follower_at_10_m_saves_what_alam_2010_measured() {
    let alone = follower_fuel_per_m(None);
    let drafting = follower_fuel_per_m(Some(Drafting::default()));
    let saving = 100.0 * (1.0 - drafting / alone);
    eprintln!("alone {alone:.4} g/m, drafting {drafting:.4} g/m, saving {saving:.2} %");
    assert!(
        (4.7..=7.7).contains(&saving),
        "follower saving {saving:.2} % outside Alam 2010's 4.7-7.7 %"
    );
}

/// The scenario's first `km` of road with an MPC follower and drafting `on`.
fn long_haul(km: f64, on: bool) -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/long_haul_lacc.toml")).unwrap();
    let mut file = sc.raw.clone();
    file.sim.distance_m = Some(km * 1000.0);
    file.sim.drafting = on;
    file.follower.controller = FollowerKind::Mpc;
    sc.with_file(file).unwrap()
}

/// The leader gains from its follower (`Scenario::leader_run_ahead_of`, one fixed-point step):
/// less fuel than alone, but no more than a steady drive on the level at the follower's mean gap
/// would save (on the hills part of the fuel lifts the truck, and coasting burns none); and the
/// step has converged: a second one (the follower driven behind the first step's leader, the
/// leader again behind it) moves the leader's fuel by under a tenth of the gain.
#[test]
fn leader_fuel_with_its_follower_behind_is_a_converged_fixed_point() {
    let sc = long_haul(20.0, true);
    let alone = sc.scenario_leader_run();
    let follower0 = sc.follower_run(&alone, sc.follower_controller().unwrap().as_mut());
    let leader1 = sc.leader_run_ahead_of(&follower0).expect("drafting on");
    let follower1 = sc.follower_run(&leader1, sc.follower_controller().unwrap().as_mut());
    let leader2 = sc.leader_run_ahead_of(&follower1).unwrap();
    let (fa, f1, f2) = (
        alone.totals.fuel_kg,
        leader1.totals.fuel_kg,
        leader2.totals.fuel_kg,
    );
    let gain = (fa - f1) / fa;
    let mean_gap = follower0.totals.mean_gap_m;
    let steady = drafting::steady_fuel_saving(
        &sc.leader_params,
        sc.speeds.v_cc,
        Drafting::default().ratio_ahead(Some(mean_gap)),
    ) / 100.0;
    let gain_step2 = LeaderGain::new(&leader1, &leader2);
    eprintln!(
        "leader alone {fa:.4} kg, with follower {f1:.4} kg ({:.2} %, steady level {:.2} % at \
         {mean_gap:.1} m), second step {f2:.4} kg ({:+.3} %); follower {:.4} -> {:.4} kg; \
         leader moved {:.1} m in step 1, {:.1} m in step 2",
        100.0 * gain,
        100.0 * steady,
        100.0 * (f2 / f1 - 1.0),
        follower0.totals.totals.fuel_kg,
        follower1.totals.totals.fuel_kg,
        LeaderGain::new(&alone, &leader1).max_position_shift_m,
        gain_step2.max_position_shift_m,
    );
    assert!(gain > 0.0 && gain <= steady, "gain {gain}, steady {steady}");
    // Converged: the second step moves the leader's fuel by under a tenth of the gain, or by
    // less than the follower MPC's own fuel resolution (0.1 %, its coarse grid): the map-priced
    // QP trades gap for fuel more freely, so the follower's gaps (and the leader's drag) answer
    // a shifted leader more than the work-priced one did. And it contracts: under half the gain.
    let moved = (f2 - f1).abs();
    assert!(
        moved < (0.1 * (fa - f1)).max(1e-3 * f1) && moved < 0.5 * (fa - f1),
        "second step moved the leader's fuel by {} kg against a gain of {} kg",
        f2 - f1,
        fa - f1
    );

    // Drafting off: no second leader run, the reported leader is the one alone.
    let off = long_haul(20.0, false);
    assert!(off.leader_run_ahead_of(&follower0).is_none());
}
