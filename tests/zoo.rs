//! The leader zoo (issue 11): the other makers' designs hold their set speeds, the PI DHSC caps a
//! descent, the human driver gives speed away on climbs, a shift's traction interruption dips the
//! speed as much as the resistance alone decelerates the truck, a recorded leader replays
//! exactly, bad logs are refused with file, line and column, and `compare` runs behind a
//! replayed zoo leader without collisions.

use std::path::Path;

use leadpredict::cmd::compare::{compare, Mode};
use leadpredict::control::{
    CruiseControl, EcoConfig, EcoDpControl, HumanConfig, HumanDriver, PiConfig, PiCruiseControl,
    SetSpeeds, TargetController,
};
use leadpredict::road::{Road, RoadBuilder};
use leadpredict::scenario::Scenario;
use leadpredict::sim::{run_leader, Clock, LeaderRun};
use leadpredict::vehicle::{presets, Truck, TruckParams};

const KMH: f64 = 1.0 / 3.6;
const DT: f64 = 0.1;

fn clock(distance_m: f64) -> Clock {
    Clock {
        dt: DT,
        duration_s: 3.0 * distance_m / 15.0,
        distance_m,
    }
}

fn truck(mass_kg: f64) -> TruckParams {
    let mut p = presets::vecto40t();
    p.mass_kg = mass_kg;
    p
}

fn drive(road: &Road, p: TruckParams, c: &mut dyn TargetController, v0: f64) -> LeaderRun {
    let distance = road.end() - road.start() - 10.0;
    run_leader(road, p, c, road.start(), v0, &clock(distance), |_| {})
}

/// Speeds [m/s] over positions [a, b] of a run.
fn speeds(run: &LeaderRun, a: f64, b: f64) -> Vec<f64> {
    run.samples
        .iter()
        .filter(|x| x.s >= a && x.s <= b)
        .map(|x| x.v)
        .collect()
}

fn speeds_default() -> SetSpeeds {
    SetSpeeds {
        v_cc: 80.0 * KMH,
        v_dhsc: 85.0 * KMH,
    }
}

/// Largest |v - v_CC| [km/h] over the last 10 km of a 15 km level road, starting 3 km/h slow.
fn level_error_kmh(c: &mut dyn TargetController) -> f64 {
    let road = RoadBuilder::new("level", 10.0).flat(15_000.0).build();
    let sp = speeds_default();
    let run = drive(&road, truck(40_000.0), c, sp.v_cc - 3.0 * KMH);
    speeds(&run, 5000.0, 14_900.0)
        .iter()
        .map(|v| (v - sp.v_cc).abs() / KMH)
        .fold(0.0, f64::max)
}

#[test]
fn pi_cruise_control_holds_its_set_speed_despite_a_wrong_mass_estimate() {
    // A controller believing the truck 40 % lighter under-feeds the rolling resistance by
    // 0.4 c_r m g = 910 N; a P loop alone would sit 910 / (0.6 m kp) = 0.13 m/s = 0.45 km/h slow.
    // The integrator removes it: after settling (time constant about 7 s; the window starts
    // 225 s in) the error must be below a quarter of that.
    let cfg = PiConfig {
        mass_error: -0.4,
        ..Default::default()
    };
    let e = level_error_kmh(&mut PiCruiseControl::new(speeds_default(), cfg));
    assert!(e < 0.11, "PI CC off its set speed by {e:.3} km/h");
}

#[test]
fn eco_dp_holds_its_set_speed_on_a_level_road() {
    // lambda = 2 k_a v_CC^3 makes v_CC the cost minimum; v_CC is on the 1 km/h grid, so the plan
    // holds it; half a grid step covers the tracking of an off-grid start.
    let e = level_error_kmh(&mut EcoDpControl::new(
        speeds_default(),
        EcoConfig::default(),
    ));
    assert!(e < 0.5, "eco DP off its set speed by {e:.3} km/h");
}

#[test]
fn human_driver_holds_its_wanted_speed_on_a_level_road() {
    // Without speed wander the foot's PI loop settles to v_CC; with the default wander (1.5 km/h
    // standard deviation) the speed stays within 4 standard deviations plus the same settling.
    let calm = HumanConfig {
        wander_kmh: 0.0,
        ..Default::default()
    };
    let e = level_error_kmh(&mut HumanDriver::new(speeds_default(), calm));
    assert!(e < 0.5, "calm human off the set speed by {e:.3} km/h");
    let e = level_error_kmh(&mut HumanDriver::new(
        speeds_default(),
        HumanConfig::default(),
    ));
    assert!(e < 4.0 * 1.5 + 0.5, "wandering human off by {e:.3} km/h");
    assert!(e > 0.5, "the default driver should wander ({e:.3} km/h)");
}

#[test]
fn pi_downhill_speed_control_caps_a_long_descent_near_v_dhsc() {
    // 4 % down for 12 km: gravity pulls 0.39 m/s^2 more than the resistance holds, far beyond the
    // engine drag, so the brake loop must hold v_DHSC; its integrator removes the proportional
    // error, so over the last 6 km the speed sits within 1 km/h of v_DHSC.
    let road = RoadBuilder::new("descent", 10.0)
        .flat(1000.0)
        .ramp(12_000.0, -0.04)
        .flat(1000.0)
        .build();
    let sp = speeds_default();
    let run = drive(
        &road,
        truck(40_000.0),
        &mut PiCruiseControl::new(sp, PiConfig::default()),
        sp.v_cc,
    );
    let v = speeds(&run, 7000.0, 13_000.0);
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(
        (lo - sp.v_dhsc).abs() < 1.0 * KMH && (hi - sp.v_dhsc).abs() < 1.0 * KMH,
        "descent speeds {:.2}-{:.2} km/h, v_DHSC {:.1}",
        lo / KMH,
        hi / KMH,
        sp.v_dhsc / KMH
    );
}

#[test]
fn the_human_driver_loses_speed_on_a_climb_that_cruise_control_holds() {
    // 25 t on 3 % for 4 km: full load holds 80 km/h (CC stays within 1 km/h), so the human's
    // loss is its own: it wants 2 km/h less per percent above 1 %, i.e. 4 km/h; at least half of
    // it must show at the top (the foot's integrator needs time to follow a moving target).
    let road = RoadBuilder::new("climb", 10.0)
        .flat(2000.0)
        .ramp(4000.0, 0.03)
        .flat(1000.0)
        .build();
    let sp = speeds_default();
    let cc = drive(&road, truck(25_000.0), &mut CruiseControl::new(sp), sp.v_cc);
    let top = |run: &LeaderRun| speeds(run, 5800.0, 6000.0)[0];
    assert!(
        (top(&cc) - sp.v_cc).abs() < 1.0 * KMH,
        "CC at the top {:.2} km/h: the climb is too steep for the test",
        top(&cc) / KMH
    );
    let calm = HumanConfig {
        wander_kmh: 0.0,
        ..Default::default()
    };
    let human = drive(
        &road,
        truck(25_000.0),
        &mut HumanDriver::new(sp, calm),
        sp.v_cc,
    );
    let loss = (sp.v_cc - top(&human)) / KMH;
    assert!(
        loss > 2.0,
        "the human lost only {loss:.2} km/h on the climb"
    );
}

#[test]
fn a_shift_interruption_decelerates_the_truck_by_its_resistance() {
    // 40 t in top gear cannot hold 80 km/h on 2 %, so CC downshifts on the climb. For the 1 s of
    // the shift the engine gives no torque: m_tot dv/dt = -(k_a v^2 + k_r cos + k_g sin), 0.29 m/s
    // here. The truck must lose that (within 5 %: v and so the drag change by < 0.5 % over the
    // second) and, without the interruption, lose less than a third of it.
    let road = RoadBuilder::new("climb", 10.0)
        .flat(1000.0)
        .ramp(5000.0, 0.02)
        .build();
    let dip = |interruption_s: f64| -> (f64, f64) {
        let mut p = truck(40_000.0);
        p.shift.interruption_s = interruption_s;
        let mut t = Truck::new(p, 0.0, 80.0 * KMH);
        let mut cc = CruiseControl::new(speeds_default());
        let mut time = 0.0;
        while t.s < 5500.0 {
            let gear = t.gear;
            let v0 = t.v;
            let cmd = cc.command(&t, &road, time, DT);
            t.step(&road, &cmd, DT);
            time += DT;
            if t.gear != gear && t.s > 1000.0 {
                let expected = -t.params.resistance(v0, road.angle(t.s)) / t.params.m_tot(t.gear);
                // The interruption covers this step and the next ones until 1 s has passed.
                for _ in 1..10 {
                    let cmd = cc.command(&t, &road, time, DT);
                    t.step(&road, &cmd, DT);
                    time += DT;
                }
                return (t.v - v0, expected);
            }
        }
        panic!("no shift on the climb");
    };
    let (dv, expected) = dip(1.0);
    assert!(
        (dv / expected - 1.0).abs() < 0.05,
        "dip {dv:.3} m/s over the shift, resistance alone gives {expected:.3}"
    );
    let (dv0, _) = dip(0.0);
    assert!(
        dv0.abs() < expected.abs() / 3.0,
        "no interruption still dipped {dv0:.3} m/s"
    );
}

/// A short hilly road and a PI leader on it, logged at 1 Hz (true speed) into `dir`.
fn write_zoo_log(dir: &Path) -> (LeaderRun, String) {
    let road = RoadBuilder::new("short_hills", 10.0)
        .flat(500.0)
        .hills(3, 1000.0, 0.025, 500.0)
        .flat(1500.0)
        .build();
    let mut text = String::from("# short hills\ns_m,grade\n");
    for (s, g) in road.bins() {
        text.push_str(&format!("{s},{g}\n"));
    }
    std::fs::write(dir.join("road.csv"), text).unwrap();
    let mut p = truck(45_000.0);
    p.shift.interruption_s = 1.0;
    let sp = speeds_default();
    let distance = road.end() - 200.0;
    let run = run_leader(
        &road,
        p,
        &mut PiCruiseControl::new(sp, PiConfig::default()),
        100.0,
        sp.v_cc,
        &clock(distance - 100.0),
        |_| {},
    );
    let mut log = String::from("t_s,position_m,speed_mps,true_speed_mps,controller,gear\n");
    for x in run.samples.iter().step_by(10) {
        log.push_str(&format!(
            "{},{},{},{},cc,{}\n",
            x.t,
            x.s,
            x.v + 0.1,
            x.v,
            x.gear + 1
        ));
    }
    std::fs::write(dir.join("leader.csv"), &log).unwrap();
    (run, log)
}

fn replay_scenario(dir: &Path, log: &str, follower: &str) -> String {
    let text = format!(
        "road = \"road.csv\"\n[sim]\ndt_s = 0.1\ncontrol_dt_s = 1.0\n\
         [leader]\nlog = \"{log}\"\n\
         [follower]\ncontroller = \"{follower}\"\ndesired_gap_m = 24\npredictor = \"auto\"\n\
         [compare]\ntrain_until_s = 100\n"
    );
    let path = dir.join("replay.toml");
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn a_replayed_log_reproduces_the_logged_speeds() {
    let dir = tempfile::tempdir().unwrap();
    let (run, _) = write_zoo_log(dir.path());
    let sc = Scenario::load(replay_scenario(dir.path(), "leader.csv", "acc")).unwrap();
    let replay = sc.scenario_leader_run();
    // At the logged instants the replay is the logged (true) speed: linear interpolation passes
    // through its nodes. Between them it is the chord, and the position integrates the chords
    // exactly, so it drifts from the truth by at most T dt^2 max|v''| / 12 over T seconds.
    let mut worst_v = 0.0f64;
    for x in run.samples.iter().step_by(10) {
        let r = replay.at((x.t / DT).round() as usize);
        assert!((r.t - x.t).abs() < 1e-9);
        worst_v = worst_v.max((r.v - x.v).abs());
    }
    assert!(
        worst_v < 1e-9,
        "replayed speed off the log by {worst_v} m/s"
    );
    let last = replay.samples.last().unwrap();
    let truth = run.at((last.t / DT).round() as usize);
    assert!(
        (last.s - truth.s).abs() < 2.0,
        "replayed position {:.2} m, logged {:.2} m",
        last.s,
        truth.s
    );
    assert_eq!(sc.leader_v0(), run.samples[0].v);
}

#[test]
fn compare_runs_behind_a_replayed_zoo_leader_without_collisions() {
    let dir = tempfile::tempdir().unwrap();
    write_zoo_log(dir.path());
    let sc = Scenario::load(replay_scenario(dir.path(), "leader.csv", "mpc")).unwrap();
    let leader = sc.scenario_leader_run();
    let (report, _) = compare(&sc, &leader).expect("compare runs");
    for m in [Mode::Constant, Mode::Predictor, Mode::Perfect] {
        let r = report.mode(m);
        assert_eq!(
            r.collisions,
            0,
            "{}: {} collisions",
            m.as_str(),
            r.collisions
        );
        assert!(r.fuel_kg > 0.0 && r.min_gap_m > 0.0);
    }
}

#[test]
fn bad_replay_logs_name_the_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let (_, log) = write_zoo_log(dir.path());
    let lines: Vec<&str> = log.lines().collect();
    let bad = |name: &str, text: String| -> String {
        std::fs::write(dir.path().join(name), text).unwrap();
        let e = Scenario::load(replay_scenario(dir.path(), name, "acc")).unwrap_err();
        e.to_string()
    };
    // 30 rows cut after file line 7: a 31 s gap, named at the next row (line 8), column t_s.
    let mut gap: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    gap.drain(7..37);
    let e = bad("gap.csv", gap.join("\n"));
    assert!(
        e.contains("gap.csv:8") && e.contains("t_s") && e.contains("gap"),
        "{e}"
    );
    // 20 Hz is faster than the format's 1-10 Hz.
    let mut fast = String::from("t_s,position_m,speed_mps\n");
    for k in 0..100 {
        fast.push_str(&format!(
            "{},{},22\n",
            k as f64 * 0.05,
            100.0 + k as f64 * 1.1
        ));
    }
    let e = bad("fast.csv", fast);
    assert!(
        e.contains("fast.csv:") && e.contains("t_s") && e.contains("Hz"),
        "{e}"
    );
    // NaN and non-monotone time come from the log parser, through the scenario.
    let mut nan: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut fields: Vec<String> = nan[4].split(',').map(str::to_string).collect();
    fields[2] = "NaN".into();
    nan[4] = fields.join(",");
    let e = bad("nan.csv", nan.join("\n"));
    assert!(e.contains("nan.csv:5") && e.contains("speed_mps"), "{e}");
    let mut back: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    back.swap(3, 4);
    let e = bad("back.csv", back.join("\n"));
    assert!(e.contains("back.csv:5") && e.contains("t_s"), "{e}");
    let e = bad("cols.csv", "t_s,speed_mps\n0,22\n1,22\n".into());
    assert!(e.contains("cols.csv:1") && e.contains("position_m"), "{e}");
    // A log together with a controller is ambiguous.
    let path = replay_scenario(dir.path(), "leader.csv", "acc");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("[leader]\n", "[leader]\ncontroller = \"pi\"\n");
    std::fs::write(&path, text).unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(e.contains("leader.controller"), "{e}");
}

#[test]
fn zoo_parameters_are_validated_with_the_field_name() {
    let dir = tempfile::tempdir().unwrap();
    write_zoo_log(dir.path());
    let path = dir.path().join("pi.toml");
    std::fs::write(
        &path,
        "road = \"road.csv\"\n[leader]\ncontroller = \"pi\"\n[leader.pi]\nmass_error = 3.0\n\
         [follower]\ncontroller = \"acc\"\n",
    )
    .unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(e.contains("leader.pi.mass_error"), "{e}");
    std::fs::write(
        &path,
        "road = \"road.csv\"\n[leader]\ncontroller = \"human\"\n[leader.human]\nreaction_s = 1.2\n\
         [follower]\ncontroller = \"acc\"\n",
    )
    .unwrap();
    let sc = Scenario::load(&path).unwrap();
    assert_eq!(sc.leader_tuning().human.reaction_s, 1.2);
    assert_eq!(sc.scenario_leader_run().controller.as_str(), "cc");
}

/// `study generalization --zoo DIR` reads the zoo's index by part; a log shorter than the 1200 s
/// of training is trained on its first 60 % (the regional road's logs are); a bad split is
/// refused with the index's file and line.
#[test]
fn the_generalization_study_reads_a_zoo_by_part_and_names_a_bad_index_line() {
    use leadpredict::generalization::{self, GeneralizationArgs, Part};
    let dir = tempfile::tempdir().unwrap();
    write_zoo_log(dir.path());
    let header = "log,road,controller,split\n";
    let rows = "leader.csv,road.csv,pi,tune\nleader.csv,road.csv,pi,holdout\n";
    std::fs::write(dir.path().join("zoo.csv"), format!("{header}{rows}")).unwrap();
    let held_out = leadpredict::cmd::zoo::read(dir.path(), Some(true)).unwrap();
    assert_eq!(held_out.len(), 1);
    assert!(held_out[0].held_out && held_out[0].design == "pi");
    let args = GeneralizationArgs {
        part: Part::All,
        predictors: vec!["constant".into()],
        train_until: 1200.0,
        limit: None,
        write_logs: None,
        zoo: Some(dir.path().to_path_buf()),
        zoo_only: true,
        out: dir.path().join("out"),
    };
    let study = generalization::run(&args).unwrap();
    assert_eq!(study.cases.len(), 2);
    let log_end = held_out[0].log.t[held_out[0].log.len() - 1];
    for c in &study.cases {
        assert!((c.train_until_s - 0.6 * log_end).abs() < 1.0, "{c:?}");
    }
    assert!(study.summaries.iter().any(|s| s.group == "zoo pi"));
    std::fs::write(
        dir.path().join("zoo.csv"),
        format!("{header}{rows}leader.csv,road.csv,pi,test\n"),
    )
    .unwrap();
    let err = format!(
        "{:#}",
        leadpredict::cmd::zoo::read(dir.path(), None).unwrap_err()
    );
    assert!(
        err.contains("zoo.csv:4") && err.contains("`split`"),
        "{err}"
    );
}

/// Every log of the zoo is replayable (`[leader] log`, which refuses recording gaps): the
/// recording truck has more power per mass than any zoo truck, so it keeps the leader within
/// radar range up every climb. With a 40 t recorder, 6 of the 40 logs lost their leader for
/// 94-866 s behind lighter trucks and dropped out of the closed-loop validation.
#[test]
fn every_zoo_log_is_recorded_without_gaps_and_replays() {
    use leadpredict::cmd::zoo::{self, ZooArgs};
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let entries = zoo::run(&ZooArgs {
        out: dir.path().to_path_buf(),
        roads: root.join("scenarios/roads"),
        seed: 1,
        per_cell: 2,
    })
    .unwrap();
    assert!(entries.len() >= 30, "{}", entries.len());
    for e in &entries {
        let path = dir.path().join(&e.log);
        if let Err(err) = leadpredict::replay::load(&path) {
            panic!("{}: {err:#}", e.log);
        }
    }
}
