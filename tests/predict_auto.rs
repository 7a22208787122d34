//! `auto` controller classifier (thesis section 7.2) on CC and LACC leaders: the 108 km long-haul
//! road, vecto40t, 80/84 km/h, 1 s samples with 0.125 m/s radar speed noise.

use std::sync::Arc;

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::predict::{
    self, AutoPredictor, EnsemblePredictor, Horizon, Observation, Predictor,
};
use leadpredict::road::Road;
use leadpredict::sensor::{SensorConfig, Sensors};
use leadpredict::vehicle::{presets, Truck};

const ROAD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/roads/vecto301_long_haul_10m.csv"
);
const TRAIN_S: f64 = 1200.0;

/// (time, position, measured speed) every second of a leader driven by `kind`.
fn leader_samples(road: &Road, kind: ControllerKind, seed: u64) -> Vec<Observation> {
    let speeds = SetSpeeds::default();
    let mut ctrl = control::make(kind, speeds);
    let mut truck = Truck::new(presets::vecto40t(), road.start(), speeds.v_cc);
    let mut sensors = Sensors::new(SensorConfig::default(), seed);
    let dt = 0.1;
    let mut out = Vec::new();
    let mut k: u64 = 0;
    while truck.s < road.end() - 50.0 {
        if k.is_multiple_of(10) {
            let t = k as f64 * dt;
            let r = sensors.radar(t, 1.0, Some((50.0, truck.v)));
            out.push(Observation {
                t,
                s: truck.s,
                v: r.relative_speed_mps,
            });
        }
        let cmd = ctrl.command(&truck, road, k as f64 * dt, dt);
        truck.step(road, &cmd, dt);
        k += 1;
    }
    out
}

/// Fraction of the test time (after the training period) the classifier names `truth`.
fn fraction_right(kind: ControllerKind, seed: u64) -> f64 {
    let road = Arc::new(Road::from_csv(ROAD).expect("long-haul road"));
    fraction_right_of(&mut AutoPredictor::new(road.clone()), &road, kind, seed)
}

/// The same for any predictor that names the controller (`auto`, the ensemble, names it from
/// the same evidence).
fn fraction_right_of(
    auto: &mut dyn Predictor,
    road: &Road,
    kind: ControllerKind,
    seed: u64,
) -> f64 {
    let samples = leader_samples(road, kind, seed);
    let (mut right, mut total) = (0usize, 0usize);
    for o in &samples {
        auto.observe(o);
        if o.t >= TRAIN_S {
            total += 1;
            right += usize::from(auto.estimates().controller == Some(kind));
        }
    }
    // Its prediction is a full trajectory from the chosen predictor.
    let traj = auto.predict(&Horizon::default());
    assert_eq!(traj.len(), Horizon::default().points());
    right as f64 / total as f64
}

#[test]
fn names_cc_on_a_cc_leader() {
    let f = fraction_right(ControllerKind::Cc, 3);
    eprintln!("CC leader: right {:.1} % of test time", 100.0 * f);
    assert!(f >= 0.95, "{f}");
}

#[test]
fn names_lacc_on_an_lacc_leader() {
    let f = fraction_right(ControllerKind::Lacc, 4);
    eprintln!("LACC leader: right {:.1} % of test time", 100.0 * f);
    assert!(f >= 0.95, "{f}");
}

#[test]
fn the_ensemble_names_both_controllers_too() {
    let road = Arc::new(Road::from_csv(ROAD).expect("long-haul road"));
    for (kind, seed) in [(ControllerKind::Cc, 3), (ControllerKind::Lacc, 4)] {
        let mut ensemble = predict::make("ensemble", road.clone()).unwrap();
        assert_eq!(ensemble.name(), "ensemble");
        let f = fraction_right_of(ensemble.as_mut(), &road, kind, seed);
        eprintln!(
            "ensemble on a {kind} leader: right {:.1} % of test time",
            100.0 * f
        );
        assert!(f >= 0.95, "{kind}: {f}");
    }
}

/// A CC predictor that never trains: constant speed, `is_trained` false.
struct NeverTrained(predict::ConstantSpeed);

impl Predictor for NeverTrained {
    fn name(&self) -> &'static str {
        "never_trained"
    }
    fn observe(&mut self, obs: &Observation) {
        self.0.observe(obs);
    }
    fn predict(&self, horizon: &Horizon) -> predict::Trajectory {
        self.0.predict(horizon)
    }
    fn is_trained(&self) -> bool {
        false
    }
    fn reset(&mut self) {
        self.0.reset();
    }
}

#[test]
fn a_believed_but_untrained_predictor_gives_way_to_the_trained_one() {
    // Behind a CC leader the belief is CC; with its predictor untrained, `auto` answers with the
    // trained grey box (which models a CC leader with the "no look-ahead" rule), not with
    // constant speed (hilly20 seed 3: 120 s of constant speed on a trusted grey box).
    let road = Arc::new(Road::from_csv(ROAD).expect("long-haul road"));
    let mut auto = AutoPredictor::with_predictors(
        Box::new(NeverTrained(predict::ConstantSpeed::new())),
        predict::SwitchedGreybox::new(road.clone()),
    );
    let mut greybox = predict::SwitchedGreybox::new(road.clone());
    let h = Horizon::default();
    let (mut cc_belief, mut greybox_trained, mut total) = (0usize, 0usize, 0usize);
    for o in leader_samples(&road, ControllerKind::Cc, 3) {
        auto.observe(&o);
        greybox.observe(&o);
        if o.t < TRAIN_S {
            continue;
        }
        total += 1;
        cc_belief += usize::from(auto.controller() == ControllerKind::Cc);
        assert_eq!(auto.is_trained(), greybox.is_trained(), "t = {}", o.t);
        if greybox.is_trained() {
            greybox_trained += 1;
            assert_eq!(auto.predict(&h), greybox.predict(&h), "t = {}", o.t);
        }
    }
    // The case arises: CC believed and the grey box trained for most of the test time.
    assert!(
        cc_belief as f64 >= 0.95 * total as f64,
        "{cc_belief} of {total}"
    );
    assert!(
        greybox_trained as f64 >= 0.5 * total as f64,
        "{greybox_trained} of {total}"
    );
}

#[test]
fn auto_is_the_ensemble_without_its_band_behind_leaders_it_recognises() {
    // Behind our own CC and LACC leaders `auto` predicts what the ensemble with the same
    // per-context scores predicts, names the
    // controller like it, and drops the band where the classifier's evidence is decisive and its
    // predictor trained and holding the mix (the band's shrink cost fuel behind leaders the
    // classifier knows).
    let road = Arc::new(Road::from_csv(ROAD).expect("long-haul road"));
    let h = Horizon::default();
    for (kind, seed) in [(ControllerKind::Cc, 3), (ControllerKind::Lacc, 4)] {
        let mut auto = predict::make("auto", road.clone()).unwrap();
        let mut ensemble = EnsemblePredictor::new(road.clone()).with_contexts();
        assert_eq!(auto.name(), "auto");
        let (mut unbanded, mut right, mut total) = (0usize, 0usize, 0usize);
        for o in leader_samples(&road, kind, seed) {
            auto.observe(&o);
            ensemble.observe(&o);
            if o.t < TRAIN_S || o.t % 10.0 != 0.0 {
                continue;
            }
            total += 1;
            right += usize::from(auto.estimates().controller == Some(kind));
            let (a, e) = (auto.predict(&h), ensemble.predict(&h));
            assert_eq!((&a.t, &a.s, &a.v), (&e.t, &e.s, &e.v), "t = {}", o.t);
            match &a.std {
                None => unbanded += 1,
                Some(sd) => assert_eq!(Some(sd), e.std.as_ref(), "t = {}", o.t),
            }
        }
        let (f_right, f_unbanded) = (right as f64 / total as f64, unbanded as f64 / total as f64);
        eprintln!(
            "auto on a {kind} leader: right {:.1} %, without band {:.1} % of test time",
            100.0 * f_right,
            100.0 * f_unbanded
        );
        assert!(f_right >= 0.95, "{kind}: {f_right}");
        // Recognised needs the belief right (>= 95 %) and decisive (a downhill seen: the
        // long-haul road has them within its first 20 km), its predictor trained and holding
        // 90 % of the mix at every horizon: behind the leader it models, for most of the drive.
        assert!(f_unbanded >= 0.5, "{kind}: {f_unbanded}");
    }
}
