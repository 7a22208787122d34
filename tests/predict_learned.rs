//! `learned` after a few minutes of road: its physics prior makes an early map predict like a
//! truck where the data have not spoken (issue 11: train earlier without losing the free run).

use std::sync::Arc;

use leadpredict::predict::{Horizon, LearnedMap, Observation, Predictor};
use leadpredict::road::{Road, RoadBuilder};

const G: f64 = 9.81;

/// A leader none of the predictors models: it pulls to `v_set` with gain 0.05 /s, loses speed on
/// climbs above 1 % (power limit), coasts with gravity on descents steeper than 1 % until it
/// brakes at `v_set + 2`, 1 s samples without noise.
fn drive(road: &Road, v_set: f64, seconds: usize) -> Vec<Observation> {
    let (mut s, mut v) = (road.start(), v_set);
    (0..seconds)
        .map(|k| {
            let o = Observation { t: k as f64, s, v };
            let g = road.grade(s);
            let dv = 0.05 * (v_set - v) - G * (g - 0.01).max(0.0) + G * (-g - 0.01).max(0.0);
            let v_next = (v + dv).min(v_set + 2.0);
            s += 0.5 * (v + v_next);
            v = v_next;
            o
        })
        .collect()
}

#[test]
fn three_minutes_of_level_road_are_enough_to_coast_down_a_descent_never_seen() {
    // Four minutes of level road, then a 4 % descent.
    let road = Arc::new(
        RoadBuilder::new("level then down", 10.0)
            .flat(5500.0)
            .ramp(3000.0, -0.04)
            .flat(3000.0)
            .build(),
    );
    let obs = drive(&road, 22.0, 400);
    let mut p = LearnedMap::new(road.clone());
    // Rows start once the smoothing window is full (7 samples) and the map is trusted at 180.
    for o in &obs[..186] {
        p.observe(o);
    }
    assert!(!p.is_trained());
    p.observe(&obs[186]);
    assert!(p.is_trained(), "trusted after three minutes of rows");
    // Level road is all it has seen: until the descent (about 5500 m) it cruises at 22 m/s.
    for o in &obs[187..240] {
        p.observe(o);
    }
    let start = obs[239];
    let to_descent = (5500.0 - start.s) / start.v;
    assert!((5.0..30.0).contains(&to_descent), "{to_descent}");
    let h = Horizon {
        length_s: 80.0,
        dt: 1.0,
    };
    let pred = p.predict(&h);
    let k_descent = to_descent.ceil() as usize;
    // The prior coasts at g (4 % - 1.5 %) = 0.25 m/s^2 less the pull back (0.1 /s per m/s): it
    // reaches the cap of the observed range plus 0.5 m/s (the map has not seen where this truck
    // brakes) within a few seconds, where a ridge towards zero kept the level road's constant
    // speed (no descent in its rows).
    let v_late = pred.v[k_descent + 10];
    assert!(v_late > 22.0 + 0.45, "{v_late} from {}", start.v);
    let v_max = pred.v.iter().copied().fold(f64::MIN, f64::max);
    assert!(v_max <= 22.0 + 0.5 + 1e-9, "{v_max}");
    // Before the descent it holds the level road's speed (a constant-speed truck so far).
    for k in 0..k_descent.saturating_sub(3) {
        assert!((pred.v[k] - start.v).abs() < 0.2, "step {k}: {}", pred.v[k]);
    }
}

#[test]
fn a_map_trusted_after_three_minutes_of_hills_beats_constant_speed_at_60_s() {
    let road = Arc::new(
        RoadBuilder::new("hills", 10.0)
            .flat(500.0)
            .hills(20, 800.0, 0.03, 800.0)
            .build(),
    );
    let obs = drive(&road, 22.0, 1200);
    let mut p = LearnedMap::new(road.clone());
    let h = Horizon {
        length_s: 60.0,
        dt: 1.0,
    };
    let (mut e_model, mut e_const) = (0.0, 0.0);
    for (k, o) in obs.iter().enumerate() {
        p.observe(o);
        // Scored from the first trusted minute to the tenth: before the old 600 rows.
        if (187..600).contains(&k) && k % 5 == 0 {
            assert!(p.is_trained());
            let truth = obs[k + 60].v;
            e_model += (p.predict(&h).v[60] - truth).powi(2);
            e_const += (o.v - truth).powi(2);
        }
    }
    // The law lies within the features' span and the prior's shape: issue 11 asks 30 % below
    // constant speed's RMSE, i.e. a squared error below 0.49 of constant's.
    assert!(e_model < 0.49 * e_const, "{e_model} vs {e_const}");
}
