//! `evaluate`: log parsing errors name the line; a run writes evaluation.json and the plot.

use std::path::Path;

use leadpredict::control::{CruiseControl, SetSpeeds};
use leadpredict::evaluate::{run, EvaluateArgs, LeaderLog};
use leadpredict::road::RoadBuilder;
use leadpredict::study::{simulate_leader_log, LeaderLogOptions};
use leadpredict::vehicle::presets;

fn parse_err(text: &str) -> String {
    LeaderLog::parse(text, Path::new("LOG.csv"))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_logs_name_the_line() {
    let e = parse_err("t_s,position_m\n0,0\n1,20\n");
    assert!(e.contains("LOG.csv:1") && e.contains("speed_mps"), "{e}");
    let e = parse_err("# comment\nt_s,position_m,speed_mps\n0,0,20\n1,20,NaN\n");
    assert!(e.contains("LOG.csv:4") && e.contains("speed_mps"), "{e}");
    let e = parse_err("t_s,position_m,speed_mps\n0,0,20\n2,40,20\n1,60,20\n");
    assert!(e.contains("LOG.csv:4") && e.contains("increase"), "{e}");
    let e = parse_err("t_s,position_m,speed_mps,controller\n0,0,20,cc\n1,20,20,acc\n");
    assert!(e.contains("LOG.csv:3") && e.contains("acc"), "{e}");
    let e = parse_err("t_s,position_m,speed_mps\n0,0,20\n1,abc,20\n");
    assert!(e.contains("LOG.csv:3") && e.contains("position_m"), "{e}");
    let ok = LeaderLog::parse(
        "t_s,speed_mps,position_m,true_speed_mps\n0,20,0,20.1\n1,20,20,20.1\n",
        Path::new("LOG.csv"),
    )
    .unwrap();
    assert_eq!(ok.s, vec![0.0, 20.0]);
    assert_eq!(ok.reference(), &[20.1, 20.1]);
}

fn write_road(dir: &Path) -> std::path::PathBuf {
    let road = RoadBuilder::new("hills", 10.0)
        .flat(1000.0)
        .hills(12, 600.0, 0.035, 1500.0)
        .hills(12, 600.0, -0.035, 1500.0)
        .build();
    let mut text = String::from("s_m,grade\n");
    for (s, g) in road.bins() {
        text.push_str(&format!("{s},{g}\n"));
    }
    let path = dir.join("road.csv");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn run_writes_report_and_plot_and_rejects_positions_off_the_road() {
    let dir = tempfile::tempdir().unwrap();
    let road_path = write_road(dir.path());
    let road = leadpredict::road::Road::from_csv(&road_path).unwrap();
    let speeds = SetSpeeds::default();
    let mut cc = CruiseControl::new(speeds);
    let log = simulate_leader_log(
        &road,
        presets::vecto40t(),
        &mut cc,
        speeds,
        &LeaderLogOptions::default(),
    );
    let log_path = dir.path().join("leader_log.csv");
    log.write_csv(&log_path).unwrap();
    let out = dir.path().join("out");
    let args = EvaluateArgs {
        log: log_path.clone(),
        road: road_path.clone(),
        predictor: "switched_arx".into(),
        train_until: 1200.0,
        out: out.clone(),
        horizon: 150.0,
    };
    let report = run(&args).unwrap();
    println!("{report}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("evaluation.json")).unwrap())
            .unwrap();
    assert_eq!(json["predictor"], "switched_arx");
    assert!(json["thesis_mode"]["nrmse"].is_number());
    assert_eq!(json["horizon_mode"]["steps"].as_array().unwrap().len(), 6);
    assert!(
        json["classifier"].is_null(),
        "switched_arx names no controller"
    );
    let svg = std::fs::read_to_string(out.join("evaluation.svg")).unwrap();
    assert!(svg.contains("<svg"));
    // Regular hills: the predictor must beat constant speed far ahead.
    assert!(report.horizon_mode.rmse_60_150 < report.horizon_mode.constant_rmse_60_150);

    let unknown = run(&EvaluateArgs {
        predictor: "nope".into(),
        ..args.clone()
    })
    .unwrap_err();
    assert!(unknown.to_string().contains("switched_arx"), "{unknown}");

    // A log sparser than the predictor's model step is refused, not misread.
    let mut sparse = log.clone();
    let every_2nd = |x: &Vec<f64>| x.iter().step_by(2).copied().collect::<Vec<f64>>();
    sparse.t = every_2nd(&log.t);
    sparse.s = every_2nd(&log.s);
    sparse.v = every_2nd(&log.v);
    sparse.true_v = log.true_v.as_ref().map(every_2nd);
    sparse.controller = log
        .controller
        .as_ref()
        .map(|c| c.iter().step_by(2).copied().collect());
    sparse.write_csv(&log_path).unwrap();
    let e = run(&args).unwrap_err().to_string();
    assert!(
        e.contains("2 s apart") && e.contains("leader_log_dt_s"),
        "{e}"
    );
    let constant = run(&EvaluateArgs {
        predictor: "constant".into(),
        ..args.clone()
    });
    assert!(constant.is_ok(), "{:?}", constant.err());

    let mut bad = log.clone();
    bad.s[10] = road.end() + 1000.0;
    bad.write_csv(&log_path).unwrap();
    let e = run(&args).unwrap_err().to_string();
    assert!(
        e.contains("leader_log.csv:12") && e.contains("outside the road"),
        "{e}"
    );
}
