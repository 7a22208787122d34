//! Overtaking in SUMO (issue 12): on the level 2-lane `flat10` network a CC leader and its
//! predictor + MPC follower catch a car crawling at 15 m/s in their lane. With `overtake = true`
//! SUMO's lane-change model takes the leader past it at our controller's speed and the follower
//! goes with its leader; with `overtake = false` both stay behind it. Its own test binary:
//! libsumo runs one simulation per process, and the two runs share a lock.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use leadpredict_sumo::config::Config;
use leadpredict_sumo::plugin::{RunSummary, Runner, TruckSummary};

static SUMO_LOCK: Mutex<()> = Mutex::new(());

/// The slow car's speed [m/s]; the trucks' set speed is 80 km/h (22.2 m/s).
const SLOW_MPS: f64 = 15.0;
/// The run: the trucks reach the car (250 m ahead, closing at 7.2 m/s) after about 35 s.
const END_S: f64 = 300.0;

fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/sumo")
}

/// Writes the route file, .sumocfg and scenario TOML into a fresh directory; returns the TOML.
fn write_scenario(overtake: bool) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lp_overtake_{}_{}", std::process::id(), overtake));
    std::fs::create_dir_all(&dir).unwrap();
    let flat10 = scenario_dir().join("flat10.rou.xml");
    // The controlled vTypes of flat10, and one slow car that keeps its lane.
    let types: String = std::fs::read_to_string(flat10)
        .unwrap()
        .lines()
        .skip_while(|l| !l.contains("<vType id=\"truck_lead_cc\""))
        .take_while(|l| !l.contains("truck_sumo"))
        .filter(|l| !l.trim_start().starts_with("<!--"))
        .map(|l| format!("{l}\n"))
        .collect();
    let routes = format!(
        r#"<routes>
{types}    <vType id="slow" vClass="passenger" maxSpeed="{SLOW_MPS}" speedFactor="1" lcSpeedGain="0"/>
    <route id="highway" edges="hw0 hw1"/>
    <vehicle id="slow" type="slow" route="highway" depart="0.0" departLane="0" departPos="330" departSpeed="{SLOW_MPS}"/>
    <vehicle id="lead" type="truck_lead_cc" route="highway" depart="0.0" departLane="0" departPos="57.0" departSpeed="22.22"/>
    <vehicle id="follow" type="truck_follower" route="highway" depart="0.0" departLane="0" departPos="16.5" departSpeed="22.22"/>
</routes>
"#
    );
    std::fs::write(dir.join("r.rou.xml"), routes).unwrap();
    let net = scenario_dir().join("flat10.net.xml");
    std::fs::write(
        dir.join("r.sumocfg"),
        format!(
            r#"<configuration>
    <input><net-file value="{}"/><route-files value="r.rou.xml"/></input>
    <time><begin value="0"/><end value="{END_S}"/><step-length value="0.1"/></time>
    <processing><step-method.ballistic value="true"/><collision.action value="warn"/>
        <time-to-teleport value="-1"/></processing>
    <random_number><seed value="42"/></random_number>
</configuration>
"#,
            net.display()
        ),
    )
    .unwrap();
    let toml = dir.join("r.toml");
    std::fs::write(
        &toml,
        format!(
            r#"sumocfg = "r.sumocfg"
truck = "vecto40t"
control_period_s = 0.1
radar_range_m = 250
seed = 1
sumo_driven = ["slow"]
overtake = {overtake}

[types.truck_lead_cc]
controller = "cc"
v_cc_kmh = 80
v_dhsc_kmh = 84

[types.truck_follower]
controller = "mpc"
predictor = "auto"
free_speed_kmh = 80
max_speed_kmh = 84
"#
        ),
    )
    .unwrap();
    toml
}

fn run(overtake: bool) -> RunSummary {
    let _guard = SUMO_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = Config::from_file(write_scenario(overtake)).unwrap();
    let mut runner = Runner::new(cfg);
    runner.extra_sumo_args = vec!["--no-warnings".into(), "true".into()];
    runner.run().unwrap()
}

fn truck<'a>(s: &'a RunSummary, id: &str) -> &'a TruckSummary {
    s.trucks.iter().find(|t| t.id == id).unwrap()
}

#[test]
fn leader_overtakes_slow_car_and_follower_goes_with_it() {
    let stay = run(false);
    let pass = run(true);
    for s in [&stay, &pass] {
        assert!(s.collisions.is_empty(), "{:?}", s.collisions);
    }
    let (lead_stay, lead_pass) = (truck(&stay, "lead"), truck(&pass, "lead"));
    let (follow_stay, follow_pass) = (truck(&stay, "follow"), truck(&pass, "follow"));
    // Without overtaking nobody changes lanes and the leader crawls behind the car from about
    // 35 s on: its mean speed is near the car's, and most of the run is spent behind it.
    assert_eq!(lead_stay.lane_changes + follow_stay.lane_changes, 0);
    assert!(lead_stay.behind_slower_s > 0.7 * END_S, "{lead_stay:?}");
    assert!(lead_stay.mean_speed_kmh < 3.6 * (SLOW_MPS + 2.0));
    // Overtaking: the leader goes out and back (keep right), the follower with it; the time
    // behind the car is the approach and a lane change's wait, well under a minute.
    assert!(lead_pass.lane_changes >= 2, "{lead_pass:?}");
    assert!(follow_pass.lane_changes >= 1, "{follow_pass:?}");
    assert!(lead_pass.behind_slower_s < 60.0, "{lead_pass:?}");
    // Speed recovers: over 300 s with at most a minute near 15 m/s the mean stays above
    // 20 m/s (72 km/h) for both trucks.
    for t in [lead_pass, follow_pass] {
        assert!(t.mean_speed_kmh > 72.0, "{t:?}");
        // SUMO never had to slow a truck for its safety: the lane changes were safe by its
        // own gap model too.
        assert_eq!(t.sumo_speed_overrides, 0, "{t:?}");
    }
    // The follower stays behind its leader at the MPC's safe distance or more (its hard
    // constraint; 0.3 m = 3 sigma of the radar's 0.1 m gap noise), with no cut-in.
    let safe = follow_pass.safe_gap_m.unwrap();
    assert!(follow_pass.cut_ins.is_empty(), "{follow_pass:?}");
    assert!(
        follow_pass.min_gap_outside_cut_ins_m.unwrap() > safe - 0.3,
        "{follow_pass:?}"
    );
}
