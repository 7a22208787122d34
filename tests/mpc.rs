//! Closed-loop tests of the MPC follower behind a CC leader on a hilly synthetic road.

use std::sync::Arc;

use leadpredict::control::{ControllerKind, CruiseControl, SetSpeeds, TargetController};
use leadpredict::follow::FollowerController;
use leadpredict::mpc::{FallbackReason, FuelPrice, MpcConfig, MpcFollower};
use leadpredict::predict::{ConstantSpeed, PerfectInformation, Predictor};
use leadpredict::road::{Road, RoadBuilder};
use leadpredict::sensor::SensorConfig;
use leadpredict::sim::{run_follower, Clock, FollowerRun, LeaderRun};
use leadpredict::vehicle::{presets, Command, Truck};

#[path = "support/hills.rs"]
mod hills;

use hills::{cc_leader, follower_start, hilly_road, leader_run, V0};

fn clock(duration_s: f64, distance_m: f64) -> Clock {
    Clock {
        dt: 0.1,
        duration_s,
        distance_m,
    }
}

fn follow(
    road: &Arc<Road>,
    leader: &LeaderRun,
    config: MpcConfig,
    predictor: Box<dyn Predictor>,
    sensors: &SensorConfig,
    clock: &Clock,
) -> (FollowerRun, MpcFollower) {
    let mpc = MpcFollower::new(config, predictor, Arc::clone(road), &presets::vecto40t());
    let (run, follower) = follow_instrumented(road, leader, mpc, false, sensors, clock);
    (run, follower.mpc)
}

/// The MPC follower as the tests drive it: notes the time of every control step that solved,
/// and when `eager` runs its pending solve right after every command, as a simulator that
/// overlaps the solves with its own step does.
struct Instrumented {
    mpc: MpcFollower,
    eager: bool,
    solve_times: Vec<f64>,
}

impl FollowerController for Instrumented {
    fn name(&self) -> &'static str {
        self.mpc.name()
    }

    fn command(
        &mut self,
        input: &leadpredict::follow::FollowerInput,
        truck: &Truck,
        road: &Road,
        dt: f64,
    ) -> Command {
        let cmd = self.mpc.command(input, truck, road, dt);
        if self.eager {
            self.mpc.solve_pending();
        }
        if self.mpc.solve_times_ms().len() > self.solve_times.len() {
            self.solve_times.push(input.t);
        }
        cmd
    }
}

/// Drives `mpc` (a 40 t truck starting at the desired gap and 80 km/h) behind `leader`.
fn follow_instrumented(
    road: &Arc<Road>,
    leader: &LeaderRun,
    mpc: MpcFollower,
    eager: bool,
    sensors: &SensorConfig,
    clock: &Clock,
) -> (FollowerRun, Instrumented) {
    let start = follower_start();
    let mut follower = Instrumented {
        mpc,
        eager,
        solve_times: Vec::new(),
    };
    let run = run_follower(road, leader, &start, &mut follower, sensors, 7, clock);
    (run, follower)
}

fn perfect(leader: &LeaderRun) -> Box<dyn Predictor> {
    Box::new(PerfectInformation::new(Arc::new(leader.truth())))
}

fn describe(name: &str, run: &FollowerRun, mpc: &MpcFollower) -> String {
    let t = &run.totals;
    let mut ms = mpc.solve_times_ms().to_vec();
    ms.sort_by(f64::total_cmp);
    let median = ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN);
    format!(
        "{name}: fuel {:.3} kg, work {:.3e} J, brake {:.3e} J, gap min {:.2} mean {:.2} m, \
         collisions {}, solves {}, median {:.2} ms",
        t.totals.fuel_kg,
        t.totals.engine_work_j,
        t.totals.brake_energy_j,
        t.min_gap_m,
        t.mean_gap_m,
        t.collisions,
        ms.len(),
        median
    )
}

/// Fuel per metre driven, so runs that end a few metres apart compare fairly.
fn fuel_per_km(run: &FollowerRun) -> f64 {
    run.totals.totals.fuel_kg / (run.totals.totals.distance_m / 1000.0)
}

#[test]
fn config_parses_with_defaults_and_rejects_unknown_fields() {
    let c: MpcConfig = toml::from_str("desired_gap_m = 30.0\n[weights]\ngap = 2.0\n").unwrap();
    assert_eq!(c.desired_gap_m, 30.0);
    assert_eq!(c.weights.gap, 2.0);
    assert_eq!(c.horizon_s, MpcConfig::default().horizon_s);
    assert!((c.safe_gap_m() - 15.0).abs() < 1e-12);
    assert!(toml::from_str::<MpcConfig>("desired_gap = 30.0\n").is_err());
    let bad = MpcConfig {
        dt_s: 0.0,
        ..MpcConfig::default()
    };
    assert_eq!(bad.validate().unwrap_err().field, "dt_s");
    assert!(MpcConfig::default().validate().is_ok());
}

#[test]
fn default_grid_spans_the_thesis_horizon() {
    let g = MpcConfig::full_resolution().grid();
    assert_eq!(g.steps(), 150);
    assert!((g.tau[150] - 150.0).abs() < 1e-9);
    let fast = MpcConfig::default().grid();
    assert!((fast.tau[fast.steps()] - 150.0).abs() < 1e-9);
}

#[test]
fn follows_on_hills_without_collision_and_perfect_information_saves_fuel() {
    let road = Arc::new(hilly_road());
    let clk = clock(3000.0, road.length() - 500.0);
    let leader = cc_leader(&road, &clk);
    let sensors = SensorConfig::default();
    let cfg = MpcConfig::default();
    let safe = cfg.safe_gap_m();
    let (constant, mpc_c) = follow(
        &road,
        &leader,
        cfg.clone(),
        Box::new(ConstantSpeed::new()),
        &sensors,
        &clk,
    );
    let (perf, mpc_p) = follow(&road, &leader, cfg, perfect(&leader), &sensors, &clk);
    eprintln!("{}", describe("constant", &constant, &mpc_c));
    eprintln!("{}", describe("perfect", &perf, &mpc_p));
    for (run, mpc) in [(&constant, &mpc_c), (&perf, &mpc_p)] {
        assert_eq!(run.totals.collisions, 0);
        assert!(
            run.totals.min_gap_m >= safe,
            "{}",
            describe("run", run, mpc)
        );
        // The follower keeps up: it covers (nearly) the leader's distance.
        assert!(run.totals.totals.distance_m > leader.totals.distance_m - 100.0);
        // The QP solved essentially always.
        assert!(mpc.status().qp.is_some_and(|s| s.usable()));
    }
    assert!(
        fuel_per_km(&perf) < fuel_per_km(&constant),
        "perfect {} vs constant {} kg/km",
        fuel_per_km(&perf),
        fuel_per_km(&constant)
    );
    // The coarse-grid QP drives like the full-resolution one: fuel within 0.1 % (issue 4).
    let (full, mpc_f) = follow(
        &road,
        &leader,
        MpcConfig::full_resolution(),
        perfect(&leader),
        &sensors,
        &clk,
    );
    eprintln!("{}", describe("perfect, full resolution", &full, &mpc_f));
    let rel = (fuel_per_km(&perf) - fuel_per_km(&full)) / fuel_per_km(&full);
    assert!(
        rel.abs() < 1e-3,
        "fast vs full resolution fuel: {:+.3} %",
        100.0 * rel
    );
}

/// The QP priced with the truck's own fuel map (the default) burns no more than the same QP
/// priced with engine work, behind the same leader with the same (perfect) prediction: the map
/// price is the cost the truck really pays, the work price a proxy that is blind to the map's
/// convexity. Tolerance 0.1 %, the QP's resolution (see the coarse-grid check above).
#[test]
fn the_fuel_map_price_burns_no_more_than_the_work_price() {
    let road = Arc::new(hilly_road());
    let clk = clock(3000.0, road.length() - 500.0);
    let leader = cc_leader(&road, &clk);
    let sensors = SensorConfig::default();
    let map = MpcConfig::default();
    assert_eq!(map.weights.fuel_price, FuelPrice::Map);
    let mut work = MpcConfig::default();
    work.weights.fuel_price = FuelPrice::Work;
    let (run_map, mpc_m) = follow(&road, &leader, map, perfect(&leader), &sensors, &clk);
    let (run_work, mpc_w) = follow(&road, &leader, work, perfect(&leader), &sensors, &clk);
    eprintln!("{}", describe("map price", &run_map, &mpc_m));
    eprintln!("{}", describe("work price", &run_work, &mpc_w));
    for run in [&run_map, &run_work] {
        assert_eq!(run.totals.collisions, 0);
    }
    let rel = fuel_per_km(&run_map) / fuel_per_km(&run_work) - 1.0;
    assert!(rel < 1e-3, "map vs work price: {:+.3} %", 100.0 * rel);
}

/// A leader that cruises, then brakes at a constant deceleration to a stop.
struct EmergencyBrake {
    cc: CruiseControl,
    at_s: f64,
    decel: f64,
}

impl TargetController for EmergencyBrake {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Cc
    }

    fn command(&mut self, truck: &Truck, road: &Road, t: f64, dt: f64) -> Command {
        if t < self.at_s {
            return self.cc.command(truck, road, t, dt);
        }
        let p = &truck.params;
        // Brake force for the requested deceleration given the resistance (engine drag included).
        let drag = -truck.k_e() * truck.coast_torque();
        let need = p.m_tot(truck.gear) * self.decel - p.resistance(truck.v, road.angle(truck.s));
        Command {
            engine_torque_nm: f64::NEG_INFINITY,
            brake_force_n: (need - drag).max(0.0),
        }
    }

    fn reset(&mut self) {
        self.cc.reset();
    }
}

fn emergency_leader(road: &Road, at_s: f64, clk: &Clock) -> LeaderRun {
    let mut ctl = EmergencyBrake {
        cc: CruiseControl::new(SetSpeeds::default()),
        at_s,
        decel: 3.0,
    };
    leader_run(road, &mut ctl, clk)
}

#[test]
fn leader_emergency_braking_from_80_kmh_gives_no_collision() {
    let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(6000.0).build());
    let clk = clock(120.0, 5000.0);
    let leader = emergency_leader(&road, 60.0, &clk);
    let v_end = leader.samples.last().unwrap().v;
    assert!(v_end < 0.1, "the leader stops ({v_end} m/s)");
    // With a solve latency, the plans built before the braking began are stale when they
    // start: the radar contradicts them and the QP is solved again at once.
    for (predictor, latency) in [
        (Box::new(ConstantSpeed::new()) as Box<dyn Predictor>, 0.0),
        (perfect(&leader), 0.0),
        (Box::new(ConstantSpeed::new()), 0.5),
    ] {
        let name = format!("{} (latency {latency} s)", predictor.name());
        let config = MpcConfig {
            solve_latency_s: latency,
            ..MpcConfig::default()
        };
        let (run, mpc) = follow(
            &road,
            &leader,
            config,
            predictor,
            &SensorConfig::default(),
            &clk,
        );
        eprintln!(
            "{}, stale plans {}",
            describe(&name, &run, &mpc),
            mpc.stale_plans()
        );
        assert_eq!(mpc.stale_plans() > 0, latency > 0.0, "{name}");
        assert_eq!(run.totals.collisions, 0, "{name}");
        // The emergency law aims to stop `emergency_floor_m` behind a braking leader.
        let floor = mpc.config().emergency_floor_m;
        assert!(
            run.totals.min_gap_m > floor,
            "{name}: {}",
            run.totals.min_gap_m
        );
    }
}

#[test]
fn radar_dropouts_of_5_s_with_emergency_braking_inside_one_give_no_collision() {
    let road = Arc::new(hilly_road());
    let clk = clock(400.0, 9000.0);
    // The leader starts braking 2 s into the third dropout: the follower is blind for 3 s of it.
    let leader = emergency_leader(&road, 302.0, &clk);
    let sensors = SensorConfig {
        dropouts: vec![(100.0, 5.0), (200.0, 5.0), (300.0, 5.0)],
        ..SensorConfig::default()
    };
    for predictor in [
        Box::new(ConstantSpeed::new()) as Box<dyn Predictor>,
        perfect(&leader),
    ] {
        let name = predictor.name();
        let (run, mpc) = follow(
            &road,
            &leader,
            MpcConfig::default(),
            predictor,
            &sensors,
            &clk,
        );
        eprintln!("{}", describe(name, &run, &mpc));
        assert_eq!(run.totals.collisions, 0, "{name}");
        assert!(run.totals.min_gap_m > 0.0, "{name}");
        // Blind but within the hold: the MPC kept running on the propagated prediction.
        let blind: Vec<_> = run
            .samples
            .iter()
            .filter(|s| !s.radar.target_present)
            .collect();
        assert!(blind.len() >= 140, "three dropouts of 5 s at 10 Hz");
    }
}

#[test]
fn lost_target_beyond_the_hold_falls_back_and_says_so() {
    let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(4000.0).build());
    let clk = clock(60.0, 3000.0);
    let leader = cc_leader(&road, &clk);
    let cfg = MpcConfig::default();
    let hold = cfg.dropout_hold_s;
    let sensors = SensorConfig {
        dropouts: vec![(20.0, 30.0)],
        ..SensorConfig::default()
    };
    let mut mpc = MpcFollower::new(
        cfg,
        Box::new(ConstantSpeed::new()),
        Arc::clone(&road),
        &presets::vecto40t(),
    );
    let start = follower_start();
    // Run until 20 s + hold + 2 s and look at the status then.
    let short = clock(20.0 + hold + 2.0, 3000.0);
    let run = run_follower(&road, &leader, &start, &mut mpc, &sensors, 3, &short);
    assert_eq!(mpc.status().fallback, Some(FallbackReason::TargetLost));
    assert!(!mpc.status().target_present);
    // It slows down while blind instead of driving on.
    let v_end = run.samples.last().unwrap().own.v;
    assert!(v_end < V0 - 0.5, "{v_end}");
    let _ = clk;
}

#[test]
fn a_target_never_seen_holds_the_speed_instead_of_braking() {
    let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(4000.0).build());
    let clk = clock(60.0, 3000.0);
    let leader = cc_leader(&road, &clk);
    // Out of radar range from the first sample: the follower cannot tell "no leader" from "not
    // seen yet".
    let sensors = SensorConfig {
        radar_range_m: 1.0,
        ..SensorConfig::default()
    };
    let mut mpc = MpcFollower::new(
        MpcConfig::default(),
        Box::new(ConstantSpeed::new()),
        Arc::clone(&road),
        &presets::vecto40t(),
    );
    let v0 = V0;
    let start = follower_start();
    let run = run_follower(&road, &leader, &start, &mut mpc, &sensors, 3, &clk);
    assert!(run.samples.iter().all(|s| !s.radar.target_present));
    assert_eq!(mpc.status().fallback, Some(FallbackReason::TargetLost));
    // A lost-target law (0.5 m/s^2) would have stopped the truck within the minute; holding the speed
    // leaves only the speed controller's ripple on flat road.
    let v_end = run.samples.last().unwrap().own.v;
    assert!((v_end - v0).abs() < 0.3, "{v_end} vs {v0}");
    assert_eq!(run.totals.collisions, 0);
}

#[test]
fn a_radar_blind_from_the_start_stops_the_truck() {
    // A radar reporting a dropout is not an empty road: anything may be ahead unseen, so the
    // follower brakes to a stop at blind_decel_mps2 (on 9b3bd6e it held 22 m/s for the minute).
    let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(4000.0).build());
    let clk = clock(30.0, 3000.0);
    let leader = cc_leader(&road, &clk);
    let sensors = SensorConfig {
        dropouts: vec![(0.0, 100.0)],
        ..SensorConfig::default()
    };
    let cfg = MpcConfig::default();
    let decel = cfg.blind_decel_mps2;
    let mut mpc = MpcFollower::new(
        cfg,
        Box::new(ConstantSpeed::new()),
        Arc::clone(&road),
        &presets::vecto40t(),
    );
    let run = run_follower(
        &road,
        &leader,
        &follower_start(),
        &mut mpc,
        &sensors,
        3,
        &clk,
    );
    // From 80 km/h at 2 m/s^2 it stops in 11 s; within 2 % of that deceleration over the first
    // 5 s (the brakes follow the command; rolling and air resistance are part of it).
    let at = |t: f64| {
        run.samples
            .iter()
            .find(|s| s.own.t >= t - 1e-9)
            .map(|s| s.own.v)
            .unwrap()
    };
    let slowed = (at(1.0) - at(6.0)) / 5.0;
    assert!((slowed - decel).abs() < 0.02 * decel, "{slowed} m/s^2");
    assert!(at(29.0) < 0.1, "{} m/s after 29 s", at(29.0));
}

#[test]
fn accessors_expose_plan_and_prediction() {
    let road = Arc::new(hilly_road());
    let clk = clock(300.0, 8000.0);
    let leader = cc_leader(&road, &clk);
    // The follower drives 30 s; the truth the perfect predictor reads covers 300 s.
    let mut first_30_s = leader.clone();
    first_30_s.samples.truncate(301);
    let (_run, mpc) = follow(
        &road,
        &first_30_s,
        MpcConfig::default(),
        perfect(&leader),
        &SensorConfig::default(),
        &clk,
    );
    let plan = mpc.plan().expect("a plan after 30 s");
    let t_end = plan.t0;
    // The reference speed starts at the measured speed and stays physical.
    let v_ref = mpc.reference_speed(t_end).unwrap();
    assert!(v_ref > 15.0 && v_ref < 26.0, "{v_ref}");
    // Perfect information: the predicted leader speed at +10/+30/+60/+150 s is the truth.
    let truth = leader.truth();
    for ahead in [10.0, 30.0, 60.0, 150.0] {
        let p = mpc.predicted_leader_speed(ahead);
        let t = t_end + ahead;
        let k = truth.t.partition_point(|&x| x < t).min(truth.t.len() - 1);
        // Within one 0.1 s sample of the truth (the prediction is sampled from it every 1 s).
        let dv = (truth.v[k] - truth.v[k.saturating_sub(1)]).abs();
        assert!(
            (p - truth.v[k]).abs() <= dv + 1e-6,
            "{ahead}: {p} vs {}",
            truth.v[k]
        );
    }
    assert!(mpc.status().solve_ms > 0.0);
    assert_eq!(mpc.name(), "mpc");
}

#[test]
fn a_solve_latency_keeps_the_gap_and_the_fuel_whenever_the_solve_runs() {
    let road = Arc::new(hilly_road());
    let clk = clock(3000.0, road.length() - 500.0);
    let leader = cc_leader(&road, &clk);
    let sensors = SensorConfig::default();
    let cfg = MpcConfig::default();
    let late = MpcConfig {
        solve_latency_s: 0.5,
        ..cfg.clone()
    };
    let (now, mpc_now) = follow(&road, &leader, cfg, perfect(&leader), &sensors, &clk);
    let (lazy, mpc_lazy) = follow(
        &road,
        &leader,
        late.clone(),
        perfect(&leader),
        &sensors,
        &clk,
    );
    let mpc = MpcFollower::new(
        late.clone(),
        perfect(&leader),
        Arc::clone(&road),
        &presets::vecto40t(),
    );
    let (eager_run, eager) = follow_instrumented(&road, &leader, mpc, true, &sensors, &clk);
    eprintln!("{}", describe("latency 0", &now, &mpc_now));
    eprintln!("{}", describe("latency 0.5 s, lazy", &lazy, &mpc_lazy));
    eprintln!(
        "{}",
        describe("latency 0.5 s, eager", &eager_run, &eager.mpc)
    );
    // Where the solve ran changes nothing.
    assert_eq!(lazy.totals.totals.fuel_kg, eager_run.totals.totals.fuel_kg);
    assert_eq!(lazy.totals.min_gap_m, eager_run.totals.min_gap_m);
    assert_eq!(
        mpc_lazy.solve_times_ms().len(),
        eager.mpc.solve_times_ms().len()
    );
    // Safety holds, and with perfect information the plans lose nothing to the 0.5 s: the own
    // truck is predicted over it, the leader is known. Allowed: twice the MPC's resolution
    // (0.1 %, the coarse-grid test above). Guarding the leader from the measurement instead of
    // from the plan's start costs 0.3 % here and fails this. One-sided: a latency that happens
    // to save fuel (-0.20 % with the map price and brake weight 1) loses nothing.
    assert_eq!(lazy.totals.collisions, 0);
    assert!(
        lazy.totals.min_gap_m >= late.safe_gap_m(),
        "{}",
        lazy.totals.min_gap_m
    );
    let rel = (fuel_per_km(&lazy) - fuel_per_km(&now)) / fuel_per_km(&now);
    assert!(rel < 2e-3, "fuel with latency: {:+.3} %", 100.0 * rel);
    let bad = MpcConfig {
        solve_latency_s: 1.5,
        ..late
    };
    assert_eq!(bad.validate().unwrap_err().field, "solve_latency_s");
}

#[test]
fn a_solve_phase_moves_the_regular_solves_onto_its_grid() {
    let road = Arc::new(hilly_road());
    let clk = clock(60.0, 3000.0);
    let leader = cc_leader(&road, &clk);
    for phase in [0.0, 0.3, 0.7] {
        let mut mpc = MpcFollower::new(
            MpcConfig::default(),
            perfect(&leader),
            Arc::clone(&road),
            &presets::vecto40t(),
        );
        mpc.set_solve_phase(phase);
        let sensors = SensorConfig::default();
        let (_, follower) = follow_instrumented(&road, &leader, mpc, false, &sensors, &clk);
        let solve_times = follower.solve_times;
        // The first solve at the first step (t = 0), every later one on the phase's grid, one
        // per second.
        assert!(solve_times[0].abs() < 1e-9, "{solve_times:?}");
        for t in &solve_times[1..] {
            let off = (t - phase).rem_euclid(1.0);
            assert!(off.min(1.0 - off) < 1e-6, "phase {phase}: solve at {t}");
        }
        assert!(
            (59..=61).contains(&solve_times.len()),
            "{}",
            solve_times.len()
        );
    }
}

/// Event-triggered re-planning (`replan_max_interval_s`): behind a CC leader on hills with
/// perfect information, regular solves are skipped while the radar and GPS stay in the plan's
/// tube, never for longer than the maximum interval, and the fuel is at most 0.1 % above
/// solving every second (the bound, the MPC's own resolution: see the coarse-grid test
/// above). It may be lower: a shifted plan keeps coasting where a new solve would trim.
#[test]
fn event_triggered_replanning_skips_solves_within_the_tube_and_keeps_the_fuel() {
    let road = Arc::new(hilly_road());
    let clk = clock(3000.0, road.length() - 500.0);
    let leader = cc_leader(&road, &clk);
    let sensors = SensorConfig::default();
    let every = MpcConfig::default();
    let triggered = MpcConfig {
        replan_max_interval_s: 5.0,
        ..every.clone()
    };
    let run = |cfg: &MpcConfig| {
        let mpc = MpcFollower::new(
            cfg.clone(),
            perfect(&leader),
            Arc::clone(&road),
            &presets::vecto40t(),
        );
        follow_instrumented(&road, &leader, mpc, false, &sensors, &clk)
    };
    let (base, base_f) = run(&every);
    let (ev, ev_f) = run(&triggered);
    eprintln!("{}", describe("every second", &base, &base_f.mpc));
    eprintln!("{}", describe("event-triggered", &ev, &ev_f.mpc));
    assert!(
        ev_f.solve_times.len() < base_f.solve_times.len(),
        "{} solves against {}",
        ev_f.solve_times.len(),
        base_f.solve_times.len()
    );
    // Never longer than the maximum interval without a solve (plus one control step).
    for w in ev_f.solve_times.windows(2) {
        assert!(
            w[1] - w[0] <= 5.0 + 0.1 + 1e-9,
            "no solve from {} to {}",
            w[0],
            w[1]
        );
    }
    assert_eq!(ev.totals.collisions, 0);
    assert!(
        ev.totals.min_gap_m >= triggered.safe_gap_m(),
        "{}",
        ev.totals.min_gap_m
    );
    let rel = (fuel_per_km(&ev) - fuel_per_km(&base)) / fuel_per_km(&base);
    assert!(rel < 1e-3, "fuel event-triggered: {:+.3} %", 100.0 * rel);
    let bad = MpcConfig {
        replan_max_interval_s: 0.5,
        ..triggered
    };
    assert_eq!(bad.validate().unwrap_err().field, "replan_max_interval_s");
}
