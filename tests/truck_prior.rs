//! The truck prior (`predict::truck_prior`): what the follower assumes about a leader it has not
//! learned yet, and the fallback that lets it answer for an untrained predictor.

use std::sync::Arc;

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::predict::{
    ConstantSpeed, Horizon, Observation, Predictor, PriorFallback, Trajectory, TruckPrior,
};
use leadpredict::road::{Road, RoadBuilder};
use leadpredict::sensor::{SensorConfig, Sensors};
use leadpredict::vehicle::{presets, Truck, TruckParams};

/// Level road, a 4 % descent, level road, a 5 % climb, level road: every regime of CC + DHSC.
fn hilly_road() -> Arc<Road> {
    Arc::new(
        RoadBuilder::new("prior", 10.0)
            .flat(3000.0)
            .ramp(1200.0, -0.04)
            .flat(1000.0)
            .ramp(1200.0, 0.05)
            .flat(6000.0)
            .build(),
    )
}

/// A CC leader's true (t, s, v) every second and the radar's view of it (0.125 m/s noise).
fn drive(road: &Road, params: TruckParams, speeds: SetSpeeds) -> (Trajectory, Vec<Observation>) {
    drive_with(ControllerKind::Cc, road, params, speeds)
}

/// [`drive`] under the controller `kind`.
fn drive_with(
    kind: ControllerKind,
    road: &Road,
    params: TruckParams,
    speeds: SetSpeeds,
) -> (Trajectory, Vec<Observation>) {
    let mut ctrl = control::make(kind, speeds);
    let mut truck = Truck::new(params, road.start(), speeds.v_cc);
    let mut sensors = Sensors::new(SensorConfig::default(), 7);
    let dt = 0.1;
    let (mut truth, mut seen) = (Trajectory::default(), Vec::new());
    let mut k: u64 = 0;
    while truck.s < road.end() - 100.0 {
        let t = k as f64 * dt;
        if k.is_multiple_of(10) {
            truth.t.push(t);
            truth.s.push(truck.s);
            truth.v.push(truck.v);
            let r = sensors.radar(t, 1.0, Some((50.0, truck.v)));
            seen.push(Observation {
                t,
                s: truck.s,
                v: r.relative_speed_mps,
            });
        }
        let cmd = ctrl.command(&truck, road, t, dt);
        truck.step(road, &cmd, dt);
        k += 1;
    }
    (truth, seen)
}

fn rmse(pred: &Trajectory, truth: &Trajectory) -> f64 {
    let n = pred.len();
    let sse: f64 = (0..n)
        .map(|k| (pred.v[k] - truth.speed_at(pred.t[k])).powi(2))
        .sum();
    (sse / n as f64).sqrt()
}

/// The prior's and constant speed's 150 s RMSE from the sample at `t0`, fed everything before,
/// and the prior's prediction.
fn errors_from(
    prior: &mut TruckPrior,
    seen: &[Observation],
    truth: &Trajectory,
    t0: f64,
) -> (f64, f64, Trajectory) {
    let mut last = None;
    for o in seen.iter().filter(|o| o.t <= t0) {
        prior.observe(o);
        last = Some(*o);
    }
    let h = Horizon::default();
    let p = prior.predict(&h);
    let c = ConstantSpeed::from_observation(&last.expect("samples before t0"), &h);
    (rmse(&p, truth), rmse(&c, truth), p)
}

#[test]
fn a_cc_truck_like_ours_is_predicted_through_a_descent_and_a_climb() {
    let road = hilly_road();
    let speeds = SetSpeeds::default();
    let (truth, seen) = drive(&road, presets::vecto40t(), speeds);
    let mut prior = TruckPrior::new(road.clone(), &presets::vecto40t(), speeds);
    // 30 s before the descent starts at 3 km: the horizon spans the descent and the climb's start.
    let t0 = truth.t[truth
        .s
        .partition_point(|&s| s < 3000.0 - 30.0 * speeds.v_cc)];
    let (e_prior, e_const, p) = errors_from(&mut prior, &seen, &truth, t0);
    eprintln!("150 s RMSE from {t0} s: prior {e_prior:.3}, constant {e_const:.3} m/s");
    // The prior is the leader's own physics; what it misses is the CC's control law (its PI
    // dynamics and shift points): well under half of constant speed's error, which misses the
    // whole descent gain and climb loss.
    assert!(e_prior < 0.5 * e_const, "{e_prior} vs {e_const}");
    assert!(prior.is_trained());
    // Never above the downhill cap by more than the radar noise smoothing leaves.
    let v_max = p.v.iter().cloned().fold(f64::MIN, f64::max);
    assert!(v_max <= speeds.v_dhsc + 0.3, "{v_max}");
}

#[test]
fn a_heavier_leader_is_still_better_predicted_than_by_constant_speed() {
    // A 60 t leader behind which a 40 t follower guesses its own mass: it loses more speed on
    // the climb than predicted, but the descent and the sign of the climb are right.
    let road = hilly_road();
    let speeds = SetSpeeds::default();
    let mut heavy = presets::vecto40t();
    heavy.mass_kg = 60_000.0;
    let (truth, seen) = drive(&road, heavy, speeds);
    let mut prior = TruckPrior::new(road.clone(), &presets::vecto40t(), speeds);
    let t0 = truth.t[truth
        .s
        .partition_point(|&s| s < 3000.0 - 30.0 * speeds.v_cc)];
    let (e_prior, e_const, _) = errors_from(&mut prior, &seen, &truth, t0);
    eprintln!("60 t leader: prior {e_prior:.3}, constant {e_const:.3} m/s");
    assert!(e_prior < e_const, "{e_prior} vs {e_const}");
}

#[test]
fn a_leader_that_breaks_the_prior_is_predicted_at_constant_speed() {
    // A leader braking to hold its speed exactly down every descent (DHSC at the cruise speed):
    // the prior's descent gain is wrong every time, and constant speed is right.
    let road = Arc::new(
        RoadBuilder::new("descents", 10.0)
            .flat(1000.0)
            .hills(8, 600.0, -0.04, 800.0)
            .flat(2000.0)
            .build(),
    );
    let speeds = SetSpeeds::default();
    let held = SetSpeeds {
        v_dhsc: speeds.v_cc,
        ..speeds
    };
    let (_, seen) = drive(&road, presets::vecto40t(), held);
    let mut prior = TruckPrior::new(road.clone(), &presets::vecto40t(), speeds);
    let mut distrusted_at = None;
    for o in &seen {
        prior.observe(o);
        if distrusted_at.is_none() && !prior.is_trained() {
            distrusted_at = Some(o.t);
        }
    }
    eprintln!("distrusted at {distrusted_at:?} s");
    assert!(
        distrusted_at.is_some(),
        "the self-check never distrusted the prior"
    );
    let last = seen.last().unwrap();
    let h = Horizon::default();
    if !prior.is_trained() {
        assert_eq!(
            prior.predict(&h).v,
            ConstantSpeed::from_observation(last, &h).v
        );
    }
}

/// Level road and six valleys (600 m at -4 %, 600 m at +4 %) 2.5 km apart: an LACC coasts into
/// a dip before each, a CC rolls down them from its cruise speed.
fn valley_road() -> Arc<Road> {
    Arc::new(
        RoadBuilder::new("valleys", 10.0)
            .flat(2000.0)
            .hills(6, 600.0, -0.04, 2500.0)
            .build(),
    )
}

/// The prior fed the leader until 40 s (at the cruise speed) before the fourth valley, after
/// three seen: the model it answers with, its and constant speed's 150 s RMSE, its prediction.
fn before_fourth_valley(kind: ControllerKind) -> (&'static str, f64, f64, Trajectory, Trajectory) {
    let road = valley_road();
    let speeds = SetSpeeds::default();
    let (truth, seen) = drive_with(kind, &road, presets::vecto40t(), speeds);
    let mut prior = TruckPrior::new(road.clone(), &presets::vecto40t(), speeds);
    let valley = 2000.0 + 3.0 * (1200.0 + 2500.0);
    let t0 = truth.t[truth
        .s
        .partition_point(|&s| s < valley - 40.0 * speeds.v_cc)];
    let (e_prior, e_const, p) = errors_from(&mut prior, &seen, &truth, t0);
    (prior.answering_model(), e_prior, e_const, p, truth)
}

#[test]
fn a_look_ahead_leader_is_recognised_and_its_coasting_dip_predicted() {
    let (model, e_prior, e_const, p, truth) = before_fourth_valley(ControllerKind::Lacc);
    eprintln!("LACC leader: {model}, prior {e_prior:.3}, constant {e_const:.3} m/s");
    assert_eq!(model, "lookahead");
    // The prior is the leader's own controller on a truck of its make: what it misses is the
    // radar noise in its start speed and the cruise-speed estimate (a few cm/s), so its error
    // is a small part of constant speed's, which misses the dip and the descent's gain.
    assert!(e_prior < 0.3 * e_const, "{e_prior} vs {e_const}");
    // The dip before the descent is in the prediction (the LACC coasts down to about 4 km/h
    // below v_CC on these valleys; a CC model would hold v_CC until the descent).
    let dip = |v: &[f64]| v.iter().cloned().fold(f64::MAX, f64::min);
    let true_dip = dip(&(0..p.len())
        .map(|k| truth.speed_at(p.t[k]))
        .collect::<Vec<_>>());
    let v_cc = SetSpeeds::default().v_cc;
    assert!(
        true_dip < v_cc - 0.5,
        "the leader did not coast: {true_dip}"
    );
    assert!(
        (dip(&p.v) - true_dip).abs() < 0.3,
        "{} vs {true_dip}",
        dip(&p.v)
    );
}

#[test]
fn a_cc_leader_keeps_the_cc_model() {
    let (model, e_prior, e_const, _, _) = before_fourth_valley(ControllerKind::Cc);
    eprintln!("CC leader: {model}, prior {e_prior:.3}, constant {e_const:.3} m/s");
    assert_eq!(model, "cc");
    assert!(e_prior < e_const, "{e_prior} vs {e_const}");
}

/// A predictor that is trained when told and predicts a fixed speed.
struct Fixed {
    v: f64,
    trained: bool,
    last: Option<Observation>,
}

impl Predictor for Fixed {
    fn name(&self) -> &'static str {
        "fixed"
    }
    fn observe(&mut self, obs: &Observation) {
        self.last = Some(*obs);
    }
    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let o = self.last.unwrap();
        Trajectory::from_speeds(o.t, o.s, horizon.dt, vec![self.v; horizon.points()])
    }
    fn is_trained(&self) -> bool {
        self.trained
    }
    fn reset(&mut self) {}
}

#[test]
fn the_fallback_answers_with_the_prior_until_the_predictor_is_trained() {
    let road = hilly_road();
    let speeds = SetSpeeds::default();
    let (_, seen) = drive(&road, presets::vecto40t(), speeds);
    let prior_alone = || Box::new(TruckPrior::new(road.clone(), &presets::vecto40t(), speeds));
    let inner = Box::new(Fixed {
        v: 5.0,
        trained: false,
        last: None,
    });
    let mut p = PriorFallback::new(inner, prior_alone());
    let mut reference = prior_alone();
    for o in seen.iter().take(120) {
        p.observe(o);
        reference.observe(o);
    }
    let h = Horizon::default();
    assert!(!p.is_trained(), "trained is the wrapped predictor's");
    assert_eq!(p.predict(&h).v, reference.predict(&h).v);
    let trained = Box::new(Fixed {
        v: 5.0,
        trained: true,
        last: None,
    });
    let mut p = PriorFallback::new(trained, prior_alone());
    p.observe(&seen[0]);
    assert!(p.is_trained());
    assert!(p.predict(&h).v.iter().all(|&v| v == 5.0));
}
