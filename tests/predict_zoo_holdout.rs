//! `auto` (the ensemble with its scores kept per road context) on the held-out part of the
//! leader zoo, the other makers' designs (PI, DP eco-driving, human): issue 11's acceptance for
//! those logs, 60-150 s RMSE >= 30 % below constant speed in the median and never more than 2 %
//! above it, and a thesis-mode NRMSE median >= 0.5 (`pooled`, the default before, reaches 0.48).

use std::path::Path;

use leadpredict::cmd::zoo::{self, ZooArgs};
use leadpredict::generalization::{self, GeneralizationArgs, Part};

#[test]
fn auto_meets_issue_11_on_the_held_out_zoo_leaders_of_other_designs() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    zoo::run(&ZooArgs {
        out: dir.path().join("zoo"),
        roads: root.join("scenarios/roads"),
        seed: 1,
        per_cell: 2,
    })
    .unwrap();
    let study = generalization::run(&GeneralizationArgs {
        part: Part::Holdout,
        predictors: vec!["auto".into()],
        train_until: 1200.0,
        limit: None,
        write_logs: None,
        zoo: Some(dir.path().join("zoo")),
        zoo_only: true,
        out: dir.path().join("study"),
    })
    .unwrap();
    let other = study
        .summaries
        .iter()
        .find(|s| s.group == "zoo other designs")
        .expect("the held-out part has logs of other designs");
    eprintln!("{other:?}");
    assert!(other.logs >= 10, "{other:?}");
    assert!(other.median_change_60_150 <= -0.30, "{other:?}");
    assert!(other.worst_change_60_150 <= 0.02, "{other:?}");
    assert!(other.median_thesis_nrmse >= 0.5, "{other:?}");
}
