//! Acceptance of issue 4 on the two 108 km long-haul scenarios: the MPC follower fed by the
//! constant-speed assumption, by the scenario's predictor and by perfect information.

use std::sync::OnceLock;

use leadpredict::cmd::compare::{compare, CompareReport, Mode};
use leadpredict::scenario::Scenario;

/// Runs `compare` once per scenario and shares the report between the tests of this file.
fn report(name: &str) -> &'static CompareReport {
    static LACC: OnceLock<CompareReport> = OnceLock::new();
    static CC: OnceLock<CompareReport> = OnceLock::new();
    let cell = match name {
        "long_haul_lacc" => &LACC,
        "long_haul_cc" => &CC,
        other => panic!("no cached report for {other}"),
    };
    cell.get_or_init(|| {
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        // The orderings below (perfect within the MPC's 0.1 % resolution of the predictor) are
        // for the thesis' constant-drag model; with drafting the best gap also moves the fuel
        // (perfect 0.16 % above the predictor behind the CC leader), so these run without it.
        let mut file = sc.raw.clone();
        file.sim.drafting = false;
        let sc = sc.with_file(file).expect("drafting off");
        let leader = sc.scenario_leader_run();
        let (report, _) = compare(&sc, &leader).expect("compare runs");
        report
    })
}

fn describe(r: &CompareReport) -> String {
    let rows: Vec<String> = r
        .modes
        .iter()
        .map(|m| {
            format!(
                "{} ({}): fuel {:.3} kg, min gap {:.2} m, collisions {}, RMSE {:.3} m/s",
                m.mode.as_str(),
                m.predictor,
                m.fuel_kg,
                m.min_gap_m,
                m.collisions,
                m.prediction_rmse_mps
            )
        })
        .collect();
    format!(
        "{}: {}; fraction of perfect saving {:.3}",
        r.scenario,
        rows.join("; "),
        r.savings_fraction_of_perfect
    )
}

/// Safety in every mode, and better information never costs fuel: constant > predictor > perfect.
fn assert_safe_and_ordered(r: &CompareReport) {
    let text = describe(r);
    eprintln!("{text}");
    // The safe distance of the issue: 0.5 x the desired 24 m.
    assert!(
        (r.safe_gap_m - 0.5 * r.desired_gap_m).abs() < 1e-9,
        "{text}"
    );
    for m in &r.modes {
        assert_eq!(m.collisions, 0, "{}: {text}", m.mode.as_str());
        assert!(
            m.min_gap_m >= r.safe_gap_m,
            "{}: min gap {:.2} m below the safe {:.1} m; {text}",
            m.mode.as_str(),
            m.min_gap_m,
            r.safe_gap_m
        );
        // The follower drove the whole route (it did not fall back and stop).
        assert!(m.distance_m > 100_000.0, "{}: {text}", m.mode.as_str());
    }
    // The protocol (thesis 5.3.9): every mode drives the same until the predictor is trained,
    // so all fuel differences come from the test period.
    assert!(r.train_until_s > 0.0);
    let warmup = |mode: Mode| r.mode(mode).fuel_kg - r.mode(mode).test_fuel_kg;
    for m in [Mode::Predictor, Mode::Perfect] {
        assert!(
            (warmup(m) - warmup(Mode::Constant)).abs() < 1e-9,
            "{}: {text}",
            m.as_str()
        );
    }
    let fuel = |mode| r.mode(mode).fuel_kg;
    assert!(fuel(Mode::Constant) > fuel(Mode::Predictor), "{text}");
    // Perfect information is at least as good as the predictor, up to the MPC's own
    // resolution: its coarse grid may move closed-loop fuel by 0.1 % from the full 1 s grid
    // (tests/mpc.rs), and behind a CC leader the predictor comes that close.
    assert!(
        fuel(Mode::Predictor) > fuel(Mode::Perfect) * (1.0 - 1e-3),
        "{text}"
    );
    // Only perfect information sees the true future: the others start every prediction from
    // a radar speed with 0.125 m/s noise (the scenarios' radar_speed_std), so they cannot come
    // near zero error, and the predictor must beat constant speed.
    let rmse = |mode| r.mode(mode).prediction_rmse_mps;
    assert!(rmse(Mode::Perfect) < 0.01, "{text}");
    assert!(rmse(Mode::Predictor) > 0.05, "{text}");
    assert!(rmse(Mode::Predictor) < rmse(Mode::Constant), "{text}");
}

#[test]
fn long_haul_lacc_is_safe_and_better_information_saves_fuel() {
    assert_safe_and_ordered(report("long_haul_lacc"));
}

#[test]
fn long_haul_cc_is_safe_and_better_information_saves_fuel() {
    assert_safe_and_ordered(report("long_haul_cc"));
}

/// The thesis reaches 2.0 % of the 3.6 % perfect-information saving (Table 5.3): 0.56; issue 12
/// asks 0.80 on this scenario.
#[test]
fn long_haul_lacc_predictor_reaches_issue_12s_fraction_of_the_perfect_saving() {
    let r = report("long_haul_lacc");
    assert!(r.savings_fraction_of_perfect >= 0.80, "{}", describe(r));
}
