//! `ensemble`, `auto` and `learned` on held-out leaders of the leader set (trucks, set speeds and roads our
//! predictors were not tuned on; see src/leader_set.rs): the acceptance of issue 11 on a few
//! held-out cases, two CC and two LACC leaders on all four roads.

use std::path::Path;

use leadpredict::evaluate::evaluate_log;
use leadpredict::leader_set::{self, TUNE_CASES};
use leadpredict::predict;
use leadpredict::sysid::stats;

/// Held-out cases: roads 0 and 2 with CC, roads 1 and 3 with LACC.
const CASES: [usize; 4] = [8, 10, 13, 15];

#[test]
fn the_ensemble_and_auto_are_never_worse_than_constant_speed_and_the_band_covers_the_truth() {
    let roads = leader_set::roads(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap();
    // `auto` is the ensemble without its band behind leaders the classifier recognises.
    for name in ["ensemble", "auto"] {
        let mut changes = Vec::new();
        for i in CASES {
            assert!(i >= TUNE_CASES, "case {i} is in the tuning part");
            let case = leader_set::case(i, &roads);
            let mut p = predict::make(name, case.road.clone()).unwrap();
            let r = evaluate_log(&case.log, p.as_mut(), 1200.0, 150.0).unwrap();
            let h = &r.horizon_mode;
            let change = h.rmse_60_150 / h.constant_rmse_60_150 - 1.0;
            eprintln!(
                "{name} case {i} ({}): 60-150 s {:+.1} % vs constant, band {:?}",
                case.label,
                100.0 * change,
                h.band
            );
            // Issue 11: never more than 2 % above constant speed on any log.
            assert!(change <= 0.02, "{name} case {i}: {change}");
            if name == "ensemble" {
                let band = h.band.as_ref().expect("the ensemble gives a band");
                // Chebyshev: whatever the error distribution, at least 75 % lie within 2 true std.
                assert!(band.within_2_std >= 0.75, "case {i}: {band:?}");
            }
            changes.push(change);
        }
        // Issue 11: 60-150 s RMSE at least 30 % below constant speed in the median.
        assert!(stats::median(&changes) <= -0.3, "{name}: {changes:?}");
    }
}
