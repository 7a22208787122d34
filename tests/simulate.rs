//! End-to-end checks of scenario loading and the `simulate` command.

#[path = "support/two_hills.rs"]
mod two_hills;

use std::path::{Path, PathBuf};

use leadpredict::scenario::Scenario;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A scenario on a short synthetic road written next to it in a temp dir.
fn short_scenario(dir: &Path, extra: &str) -> PathBuf {
    two_hills::write_road(dir);
    let text = format!(
        "road = \"road.csv\"\n[leader]\ncontroller = \"cc\"\n[follower]\ncontroller = \"acc\"\n{extra}"
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn shipped_scenarios_load() {
    for name in ["long_haul_cc.toml", "long_haul_lacc.toml"] {
        let sc = Scenario::load(repo().join("scenarios").join(name)).unwrap();
        // The VECTO long-haul profile is 108.2 km.
        assert!(
            (sc.road.length() - 108_200.0).abs() < 200.0,
            "{}",
            sc.road.length()
        );
    }
}

#[test]
fn simulate_writes_outputs_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_scenario(dir.path(), "[sim]\nseed = 3\n");
    let a = leadpredict::cmd::simulate::run(&sc, &dir.path().join("a")).unwrap();
    let b = leadpredict::cmd::simulate::run(&sc, &dir.path().join("b")).unwrap();
    for f in [
        "timeseries.csv",
        "leader_log.csv",
        "summary.json",
        "speed.svg",
        "road.svg",
        "torque.svg",
        "gap.svg",
    ] {
        assert!(dir.path().join("a").join(f).exists(), "{f} missing");
    }
    let read = |d: &str, f: &str| std::fs::read_to_string(dir.path().join(d).join(f)).unwrap();
    assert_eq!(read("a", "timeseries.csv"), read("b", "timeseries.csv"));
    assert_eq!(read("a", "leader_log.csv"), read("b", "leader_log.csv"));
    assert_eq!(a.follower.fuel_kg, b.follower.fuel_kg);
    // The leader drives the road minus the initial gap; the follower keeps a positive gap.
    assert!(
        (a.distance_m - (8000.0 - 24.0)).abs() < 30.0,
        "{}",
        a.distance_m
    );
    assert!(a.follower.min_gap_m.unwrap() > 0.0);
    let json: serde_json::Value = serde_json::from_str(&read("a", "summary.json")).unwrap();
    for key in [
        "fuel_kg",
        "engine_work_J",
        "brake_energy_J",
        "mean_speed_mps",
    ] {
        assert!(json["leader"][key].is_number(), "leader.{key}");
        assert!(json["follower"][key].is_number(), "follower.{key}");
    }
    assert!(json["follower"]["min_gap_m"].is_number());
    assert!(json["distance_m"].is_number() && json["duration_s"].is_number());
    // The leader log is in the `evaluate` format.
    let log = read("a", "leader_log.csv");
    assert!(log.starts_with("t_s,position_m,speed_mps,true_speed_mps,controller\n"));
    // A different seed changes the sensor noise and so the log.
    let sc2 = short_scenario(dir.path(), "[sim]\nseed = 4\n");
    leadpredict::cmd::simulate::run(&sc2, &dir.path().join("c")).unwrap();
    assert_ne!(read("a", "leader_log.csv"), read("c", "leader_log.csv"));
}

#[test]
fn bad_road_file_names_file_and_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_scenario(dir.path(), "");
    std::fs::write(
        dir.path().join("road.csv"),
        "s_m,grade\n0,0.01\n10,0.02\n5,0.0\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let err = leadpredict::cmd::simulate::run(&sc, &out)
        .unwrap_err()
        .to_string();
    assert!(err.contains("road.csv:4"), "{err}");
    assert!(!out.exists());
    std::fs::write(dir.path().join("road.csv"), "s_m,slope\n0,0.01\n").unwrap();
    let err = leadpredict::cmd::simulate::run(&sc, &out)
        .unwrap_err()
        .to_string();
    assert!(err.contains("road.csv:1") && err.contains("grade"), "{err}");
    assert!(!out.exists());
}

#[test]
fn bad_scenario_names_the_field_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cases = [
        ("[leader]\nspeed = 3\n", "speed"),
        ("[sim]\ndt_s = -1\n", "sim.dt_s"),
        ("[sim]\ndt_s = \"fast\"\n", "dt_s"),
        ("[sensor]\nradar_speed_std = -0.1\n", "radar_speed_std"),
        ("[bogus]\nx = 1\n", "bogus"),
        // `simulate` checks what `compare` needs too, with the line of a bad [mpc] key.
        ("[mpc]\nfoo = 1\n", "line 7"),
        ("[mpc]\ndesired_gap_m = 30\n", "follower] desired_gap_m"),
        ("[mpc]\ndt_s = -1\n", "mpc.dt_s"),
        ("[sim]\ndistance_m = 200000\n", "sim.distance_m"),
        ("[sim]\nmu = 2.0\n", "sim.mu"),
        (
            "[compare]\nperfect_reach_s = -5\n",
            "compare.perfect_reach_s",
        ),
        (
            "[sensor]\ndropouts = [[10, -1]]\n",
            "sensor.dropouts[0] duration",
        ),
    ];
    for (extra, field) in cases {
        // Splice the extra lines into the matching section (or append a new one).
        let sc = short_scenario(dir.path(), extra);
        let text = std::fs::read_to_string(&sc).unwrap();
        let fixed = if extra.starts_with("[leader]") {
            text.replacen("[leader]\ncontroller = \"cc\"\n", "", 1)
                .replace("[leader]\nspeed", "[leader]\ncontroller = \"cc\"\nspeed")
        } else {
            text
        };
        std::fs::write(&sc, fixed).unwrap();
        let err = leadpredict::cmd::simulate::run(&sc, &out)
            .unwrap_err()
            .to_string();
        assert!(err.contains(field), "expected `{field}` in: {err}");
        assert!(err.contains("scenario.toml"), "{err}");
        assert!(!out.exists());
    }
    let sc = short_scenario(dir.path(), "");
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("[leader]\n", "[leader]\npreset = \"bus\"\n");
    std::fs::write(&sc, text).unwrap();
    let err = leadpredict::cmd::simulate::run(&sc, &out)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("leader.preset") && err.contains("vecto40t"),
        "{err}"
    );
    // Set speeds beyond what a truck holds, and a predictor that does not exist (even for an
    // ACC follower, which does not use it: the file is wrong either way).
    for (from, to, field) in [
        (
            "controller = \"cc\"\n",
            "controller = \"cc\"\nv_cc_kmh = 300\n",
            "leader.v_cc_kmh",
        ),
        (
            "controller = \"acc\"\n",
            "controller = \"acc\"\npredictor = \"kalman\"\n",
            "follower.predictor",
        ),
    ] {
        let sc = short_scenario(dir.path(), "");
        let text = std::fs::read_to_string(&sc).unwrap().replacen(from, to, 1);
        std::fs::write(&sc, text).unwrap();
        let err = leadpredict::cmd::simulate::run(&sc, &out)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(field) && err.contains("scenario.toml"),
            "{err}"
        );
        assert!(!out.exists());
    }
    // A missing road names the scenario and its `road` field's value.
    let sc = short_scenario(dir.path(), "");
    std::fs::remove_file(dir.path().join("road.csv")).unwrap();
    let err = Scenario::load(&sc).unwrap_err().to_string();
    assert!(
        err.contains("scenario.toml") && err.contains("road.csv"),
        "{err}"
    );
}

#[test]
fn an_edited_scenario_derives_its_values_again() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Scenario::load(short_scenario(dir.path(), "")).unwrap();
    // The default distance is the road ahead of the leader, which starts one initial gap in.
    assert!((sc.clock.distance_m - (sc.road.length() - 24.0)).abs() < 1e-9);
    let mut file = sc.raw.clone();
    file.follower.desired_gap_m = 60.0;
    file.follower.mass_kg = Some(55_000.0);
    let edited = sc.with_file(file).unwrap();
    assert!((edited.clock.distance_m - (sc.road.length() - 60.0)).abs() < 1e-9);
    assert_eq!(edited.follower_params.mass_kg, 55_000.0);
    assert_eq!(edited.mpc.desired_gap_m, 60.0);
    let mut bad = sc.raw.clone();
    bad.follower.mass_kg = Some(-1.0);
    let err = sc.with_file(bad).unwrap_err().to_string();
    assert!(err.contains("follower.mass_kg"), "{err}");
}

#[test]
fn a_repeated_road_is_driven_again_lap_after_lap() {
    // The two-hills road starts and ends level, so each lap after the first drives exactly the
    // same profile at the same cruise state: a leader's fuel over three laps is three times one
    // lap's, up to the first lap's start (the truck starts at its set speed, so the transient is
    // small: 1 % of three laps is about 30 s of cruising fuel).
    let dir = tempfile::tempdir().unwrap();
    let lap =
        leadpredict::cmd::simulate::run(&short_scenario(dir.path(), ""), &dir.path().join("one"))
            .unwrap();
    let road_m = 8000.0;
    let three = short_scenario(
        dir.path(),
        &format!(
            "[sim]\npast_road_end = \"repeat\"\ndistance_m = {}\n",
            3.0 * road_m - 24.0
        ),
    );
    let laps = leadpredict::cmd::simulate::run(&three, &dir.path().join("three")).unwrap();
    assert!(
        (laps.leader.distance_m - 3.0 * lap.leader.distance_m).abs() < 50.0,
        "leader drove {} m, one lap {} m",
        laps.leader.distance_m,
        lap.leader.distance_m
    );
    let ratio = laps.leader.fuel_kg / (3.0 * lap.leader.fuel_kg);
    assert!(
        (ratio - 1.0).abs() < 0.01,
        "three laps / 3 one lap = {ratio}"
    );
    // Without `repeat` the same distance is refused, and the message says how to ask for it.
    let stop = short_scenario(
        dir.path(),
        &format!("[sim]\ndistance_m = {}\n", 3.0 * road_m - 24.0),
    );
    let err = Scenario::load(&stop).unwrap_err().to_string();
    assert!(
        err.contains("sim.distance_m") && err.contains("past_road_end"),
        "{err}"
    );
}
