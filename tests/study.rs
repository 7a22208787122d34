//! `study greybox` (section 3.4) and `study blackbox`.

use std::path::PathBuf;

use leadpredict::study::{greybox, GreyboxArgs};

fn road_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/roads/vecto301_long_haul_10m.csv")
}

#[test]
fn greybox_noise_free_is_exact_and_noisy_closed_loop_is_not() {
    let study = greybox(&GreyboxArgs {
        road: road_path(),
        noise: 0.125,
        sample_s: 0.5,
        duration_s: 1200.0,
        seed: 1,
        start_m: 45_000.0,
    })
    .unwrap();
    println!("{study}");
    assert_eq!(study.cases.len(), 4);
    for c in study.cases.iter().filter(|c| c.noise_std == 0.0) {
        // Round-off: the error bound of least squares is about cond x eps (x a small factor).
        for e in c.relative_errors {
            assert!(
                e < 100.0 * c.roundoff_bound && e < 1e-6,
                "{}: {:?}",
                c.name,
                c.relative_errors
            );
        }
    }
    let noisy_cl = &study.cases[3];
    assert!(noisy_cl.closed_loop && noisy_cl.noise_std > 0.0);
    let [ke, ka, kr, kg] = noisy_cl.relative_errors;
    // Table 3.6: drag and rolling resistance errors far above 100 %, the largest of the four.
    assert!(ka > 1.0 && kr > 1.0, "{:?}", noisy_cl.relative_errors);
    assert!(ka.min(kr) > ke.max(kg), "{:?}", noisy_cl.relative_errors);
    assert!(study.to_string().contains("collinear"));
}
