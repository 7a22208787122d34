//! `leadpredict-sumo paired` through the binary: a file paired with itself gives a zero saving on
//! every seed (the two arms see the same traffic and noise), and the seed reaches the run (other
//! seeds, other fuel).

use std::path::Path;
use std::process::Command;

#[test]
fn a_scenario_paired_with_itself_saves_nothing_on_every_seed_and_seeds_differ() {
    let sumo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/sumo");
    let file = sumo.join("hilly20_mpc_predictor.toml");
    let out = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_leadpredict-sumo"))
        .arg("paired")
        .arg(&file)
        .arg(&file)
        .args(["--seeds", "1-2", "--end", "60", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("paired.json")).unwrap())
            .unwrap();
    let seeds = study["seeds"].as_array().unwrap();
    assert_eq!(seeds.len(), 2);
    let fuel = |k: usize, arm: &str| seeds[k][arm]["followers_fuel_g"].as_f64().unwrap();
    for (k, seed) in seeds.iter().enumerate() {
        assert!(fuel(k, "baseline") > 0.0);
        assert_eq!(
            fuel(k, "baseline"),
            fuel(k, "treatment"),
            "seed {k}: not paired"
        );
        assert_eq!(seed["saving"].as_f64().unwrap(), 0.0);
        assert_eq!(
            seed["baseline"]["brake_rule"], seed["treatment"]["brake_rule"],
            "seed {k}: the brake rule is not paired"
        );
        // Within 60 s five of hilly20's six MPC followers depart (p3_1 at 92 s), each 2.2 s
        // behind a truck of its platoon: each is checked against it or excepted for a cut-in.
        let rule = &seed["baseline"]["brake_rule"];
        let counted = rule["checked"].as_u64().unwrap() + rule["cut_in_excepted"].as_u64().unwrap();
        assert_eq!(counted, 5, "{rule}");
    }
    assert_ne!(
        fuel(0, "baseline"),
        fuel(1, "baseline"),
        "the seed did not reach the run"
    );
    let s = &study["saving"];
    assert_eq!(s["n"], 2);
    assert_eq!(
        (s["ci95_low"].as_f64(), s["ci95_high"].as_f64()),
        (Some(0.0), Some(0.0))
    );
    assert!(out.path().join("paired.csv").is_file());
    assert!(stdout.contains("saving over 2 seeds"), "{stdout}");
    assert!(stdout.contains("braking over 1.3x"), "{stdout}");
    // A bad seed list is refused before anything runs.
    let bad = Command::new(env!("CARGO_BIN_EXE_leadpredict-sumo"))
        .arg("paired")
        .arg(&file)
        .arg(&file)
        .args(["--seeds", "3-1", "--out"])
        .arg(out.path().join("bad"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--seeds `3-1`"));
    assert!(!out.path().join("bad").exists());
}
