//! The MPC falls back towards constant speed where the prediction is unsure (`[mpc]
//! band_shrink`, thesis 7.1): a predictor that keeps announcing a slowdown that never comes, but
//! says honestly how unsure it is, must cost the follower little more fuel than no prediction.

use std::sync::Arc;

use leadpredict::control::{CruiseControl, SetSpeeds};
use leadpredict::mpc::{MpcConfig, MpcFollower};
use leadpredict::predict::{ConstantSpeed, Horizon, Observation, Predictor, Trajectory};
use leadpredict::road::{Road, RoadBuilder};
use leadpredict::sensor::SensorConfig;
use leadpredict::sim::{run_follower, Clock, FollowerRun};
use leadpredict::vehicle::presets;

#[path = "support/hills.rs"]
#[allow(dead_code)] // the hilly road and the CC leader of the other tests are not needed here
mod hills;

use hills::{follower_start, leader_run};

/// Announces, at every sample, that the leader slows by `dip_mps` over the next 30 s and
/// recovers over the 30 s after it, with a band of `std_mps` at every point.
struct CryWolf {
    last: Option<Observation>,
    dip_mps: f64,
    std_mps: f64,
}

impl Predictor for CryWolf {
    fn name(&self) -> &'static str {
        "cry_wolf"
    }

    fn observe(&mut self, obs: &Observation) {
        self.last = Some(*obs);
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some(obs) = self.last else {
            return Trajectory::default();
        };
        let v = (0..horizon.points())
            .map(|k| {
                let tau = k as f64 * horizon.dt;
                let dip = if tau <= 30.0 {
                    tau / 30.0
                } else {
                    (1.0 - (tau - 30.0) / 30.0).max(0.0)
                };
                obs.v - self.dip_mps * dip
            })
            .collect();
        let mut t = Trajectory::from_speeds(obs.t, obs.s, horizon.dt, v);
        t.std = Some(vec![self.std_mps; t.len()]);
        t
    }

    fn is_trained(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        self.last = None;
    }
}

fn level_road() -> Road {
    RoadBuilder::new("level", 10.0).flat(12_000.0).build()
}

fn drive(road: &Arc<Road>, config: MpcConfig, predictor: Box<dyn Predictor>) -> FollowerRun {
    let clock = Clock {
        dt: 0.1,
        duration_s: 400.0,
        distance_m: 11_000.0,
    };
    let leader = leader_run(road, &mut CruiseControl::new(SetSpeeds::default()), &clock);
    let mut mpc = MpcFollower::new(config, predictor, Arc::clone(road), &presets::vecto40t());
    let sensors = SensorConfig::default();
    run_follower(
        road,
        &leader,
        &follower_start(),
        &mut mpc,
        &sensors,
        7,
        &clock,
    )
}

fn fuel_per_km(run: &FollowerRun) -> f64 {
    run.totals.totals.fuel_kg / (run.totals.totals.distance_m / 1000.0)
}

/// Mutation that fails it: `band_shrink = 0` in `MpcConfig::default` (or `shrink_towards_constant`
/// returning the prediction unchanged): the follower then acts on the whole false slowdown.
#[test]
fn an_unsure_false_slowdown_costs_a_fraction_of_what_it_costs_when_trusted() {
    let road = Arc::new(level_road());
    let wolf = |std_mps| {
        Box::new(CryWolf {
            last: None,
            dip_mps: 5.0,
            std_mps,
        })
    };
    let trusting = MpcConfig {
        band_shrink: 0.0,
        ..MpcConfig::default()
    };
    let base = fuel_per_km(&drive(
        &road,
        MpcConfig::default(),
        Box::new(ConstantSpeed::new()),
    ));
    let trusted = drive(&road, trusting, wolf(10.0));
    let banded = drive(&road, MpcConfig::default(), wolf(10.0));
    let excess = |run: &FollowerRun| fuel_per_km(run) / base - 1.0;
    let text = format!(
        "constant {base:.5} kg/km; false slowdown trusted {:+.3} %, with its 10 m/s band {:+.3} %",
        100.0 * excess(&trusted),
        100.0 * excess(&banded)
    );
    eprintln!("{text}");
    for run in [&trusted, &banded] {
        assert_eq!(run.totals.collisions, 0, "{text}");
    }
    // The premise: acting on the false 5 m/s dips costs fuel (coasting and catching up again),
    // well above the 0.1 % the MPC's coarse grid may move it (tests/mpc.rs).
    assert!(excess(&trusted) > 0.002, "{text}");
    // A 5 m/s change inside a 10 m/s band keeps at most 25 / (25 + 100) = 1/5 of its size, and the
    // fuel lost to a dip grows at least linearly with it: at most about a fifth of the loss,
    // 0.3 allowing for the radar noise and the MPC's resolution.
    assert!(excess(&banded) <= 0.3 * excess(&trusted), "{text}");
}
