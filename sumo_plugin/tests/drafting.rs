//! Drafting in SUMO against the in-process simulation: two trucks alone on the level straight
//! `flat10` network (scenarios/sumo/flat10_drafting.toml: a CC leader, a predictor + MPC follower
//! 24 m behind, no radar noise), the same core controllers and truck model in both. With the same
//! bumper-to-bumper gap the follower's air drag, and so its fuel, must be the same (issue 17:
//! within 1 %); so must the leader's, which SUMO couples to its real follower and the in-process
//! run gets by driving the leader again with the recorded follower behind it
//! (`sim::run_leader_ahead_of`). Its own test binary: libsumo runs one simulation per process.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::follow::{RetargetingMpc, SafetyLayer};
use leadpredict::mpc::MpcConfig;
use leadpredict::road::RoadBuilder;
use leadpredict::sim::{
    run_follower, run_leader_ahead_of, Behind, Clock, FollowerRun, FollowerStart, LeaderRun,
};
use leadpredict::units;
use leadpredict::vehicle::{presets, Drafting};
use leadpredict_sumo::config::{Config, TypeControl};
use leadpredict_sumo::plugin::{Runner, TruckSummary};

/// The acceptance: follower fuel within 1 % of the in-process run.
const FUEL_TOL: f64 = 0.01;
/// flat10.rou.xml: both trucks depart at t = 0 and SUMO inserts them at its first step.
const SUMO_STEP_S: f64 = 0.1;
/// flat10.rou.xml: the follower's front bumper departs at 16.5 m, the leader's back bumper
/// 24 m ahead (its front at 57 m).
const FOLLOWER_START_M: f64 = 16.5;
const START_GAP_M: f64 = 24.0;
const START_SPEED_MPS: f64 = 22.22;

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/sumo/flat10_drafting.toml")
}

/// The scenario's two trucks in process: `run_leader` with the leader type's CC, then
/// `run_follower` with the follower type's MPC behind the core's safety layer, as the plugin
/// builds them; `drafting` for the follower's truck model and its MPC. Returns the leader alone,
/// the follower and, with drafting, the leader driven again with that follower behind it.
fn in_process(cfg: &Config, drafting: bool) -> (LeaderRun, FollowerRun, Option<LeaderRun>) {
    let params = presets::by_name(&cfg.truck).unwrap();
    // The level road the network was built from (10 km), in 10 m bins as the plugin's shape map.
    let road = Arc::new(RoadBuilder::new("flat10", 10.0).flat(10_000.0).build());
    let Some(TypeControl::Cc {
        v_cc_kmh,
        v_dhsc_kmh,
        ..
    }) = cfg.types.get("truck_lead_cc")
    else {
        panic!("flat10_drafting.toml: truck_lead_cc is a cc type");
    };
    let Some(TypeControl::Mpc {
        predictor,
        free_speed_kmh,
        max_speed_kmh,
        mpc,
        ..
    }) = cfg.types.get("truck_follower")
    else {
        panic!("flat10_drafting.toml: truck_follower is an mpc type");
    };
    // SUMO's trucks start after its first step and stop at end_s.
    let duration_s = cfg.end_s.unwrap() - SUMO_STEP_S;
    let clock = Clock {
        dt: SUMO_STEP_S,
        duration_s,
        distance_m: f64::INFINITY,
    };
    let speeds = |cc: f64, dhsc: f64| SetSpeeds {
        v_cc: units::kmh(cc),
        v_dhsc: units::kmh(dhsc),
    };
    // The leader's position is its back bumper here (the sim's gap is leader s - follower s).
    let leader_run = |behind: Option<Behind>| {
        let mut cc = control::make(ControllerKind::Cc, speeds(*v_cc_kmh, *v_dhsc_kmh));
        run_leader_ahead_of(
            &road,
            params.clone(),
            cc.as_mut(),
            FOLLOWER_START_M + START_GAP_M,
            START_SPEED_MPS,
            &clock,
            behind,
            |_| {},
        )
    };
    let leader = leader_run(None);
    let drafting = drafting.then(Drafting::default);
    let mut mpc = RetargetingMpc::new(
        predictor,
        MpcConfig {
            drafting,
            ..(**mpc).clone()
        },
        speeds(*free_speed_kmh, *max_speed_kmh),
        Arc::clone(&road),
        params.clone(),
    )
    .unwrap();
    // As the plugin on its first sight of the leader: solve phase 0; length 0 because the sim's
    // leader position is already its back bumper.
    mpc.retarget(Some(0.0), 0.0);
    let mut follower = SafetyLayer::new(mpc);
    let start = FollowerStart {
        params: params.clone(),
        gap_m: START_GAP_M,
        v0: START_SPEED_MPS,
        control_dt: cfg.control_period_s,
        drafting,
    };
    let follower = run_follower(
        &road,
        &leader,
        &start,
        &mut follower,
        &cfg.sensor,
        cfg.seed,
        &clock,
    );
    let ahead = drafting.map(|d| {
        leader_run(Some(Behind {
            follower: &follower,
            drafting: &d,
        }))
    });
    (leader, follower, ahead)
}

fn truck<'a>(trucks: &'a [TruckSummary], id: &str) -> &'a TruckSummary {
    trucks.iter().find(|t| t.id == id).unwrap()
}

#[test]
fn fuel_with_drafting_matches_the_in_process_run() {
    let cfg = Config::from_file(scenario()).unwrap();
    assert!(cfg.drafting, "the scenario is the drafting check");
    let sumo = Runner::new(cfg.clone()).run().unwrap();
    assert!(sumo.collisions.is_empty(), "{:?}", sumo.collisions);
    let follow = truck(&sumo.trucks, "follow");

    let (alone, with, ahead) = in_process(&cfg, true);
    let (_, without, _) = in_process(&cfg, false);
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let sumo_fuel_kg = follow.fuel_model_g / 1000.0;
    // Same time driven at the same speed: the same distance (the ballistic SUMO step and RK4
    // agree at constant speed; 0.1 % is 9 m of 8.9 km).
    assert!(
        rel(follow.distance_m, with.totals.totals.distance_m) < 1e-3,
        "distance SUMO {} m, in process {} m",
        follow.distance_m,
        with.totals.totals.distance_m
    );
    // The same gap kept (the MPC's desired 24 m): SUMO's bumper-to-bumper gap is the sim's gap.
    assert!(
        (follow.mean_gap_m.unwrap() - with.totals.mean_gap_m).abs() < 0.5,
        "mean gap SUMO {:?} m, in process {} m",
        follow.mean_gap_m,
        with.totals.mean_gap_m
    );
    assert!(
        rel(sumo_fuel_kg, with.totals.totals.fuel_kg) < FUEL_TOL,
        "follower fuel SUMO {sumo_fuel_kg:.4} kg, in process {:.4} kg",
        with.totals.totals.fuel_kg
    );
    // The check can see drafting: ignoring it in process moves the fuel by more than three times
    // the tolerance (c_D x 0.875 at 24 m, a few % of fuel on the level).
    assert!(
        rel(sumo_fuel_kg, without.totals.totals.fuel_kg) > 3.0 * FUEL_TOL,
        "drafting off in process gives {:.4} kg, SUMO with drafting {sumo_fuel_kg:.4} kg",
        without.totals.totals.fuel_kg
    );
    // The leader: SUMO's (its real follower behind it) against the in-process leader driven
    // again with the recorded follower behind; alone it burns more than the tolerance more
    // (c_D x 0.95 at 24 m), so the check sees the leader's gain.
    let sumo_leader_kg = truck(&sumo.trucks, "lead").fuel_model_g / 1000.0;
    let ahead_kg = ahead.expect("drafting on").totals.fuel_kg;
    assert!(
        rel(sumo_leader_kg, ahead_kg) < FUEL_TOL,
        "leader fuel SUMO {sumo_leader_kg:.4} kg, in process with its follower {ahead_kg:.4} kg"
    );
    assert!(
        rel(sumo_leader_kg, alone.totals.fuel_kg) > FUEL_TOL,
        "leader alone {:.4} kg, SUMO with its follower {sumo_leader_kg:.4} kg",
        alone.totals.fuel_kg
    );
    eprintln!(
        "flat10 follower fuel: SUMO {sumo_fuel_kg:.4} kg, in process {:.4} kg ({:+.3} %), \
         in process without drafting {:.4} kg; leader: SUMO {sumo_leader_kg:.4} kg, in process \
         with its follower {ahead_kg:.4} kg ({:+.3} %), alone {:.4} kg",
        with.totals.totals.fuel_kg,
        100.0 * (sumo_fuel_kg / with.totals.totals.fuel_kg - 1.0),
        without.totals.totals.fuel_kg,
        100.0 * (sumo_leader_kg / ahead_kg - 1.0),
        alone.totals.fuel_kg
    );
}
