//! The MPC falls back towards constant speed where the prediction is unsure (`[mpc]
//! band_shrink_fall` / `band_shrink_rise`, thesis 7.1): a predictor that keeps announcing a
//! change that never comes, but says honestly how unsure it is, must cost the follower little
//! more fuel than no prediction. By default only speed-ups are shrunk (`mpc::band` says why).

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

/// Announces, at every sample, that the leader changes its speed by `-dip_mps` over the next 30
/// s and recovers over the 30 s after it (a slowdown for `dip_mps` > 0, a speed-up for < 0),
/// with a band of `std_mps` at every point.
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

/// A false change of `dip_mps` (see [`CryWolf`]) with a 10 m/s band, driven with `shrunk` and
/// with `trusting`: the fuel per km of each above constant speed's, and a text to report them.
fn excess_trusted_and_shrunk(
    dip_mps: f64,
    trusting: MpcConfig,
    shrunk: MpcConfig,
) -> (f64, f64, String) {
    let road = Arc::new(level_road());
    let wolf = |std_mps| {
        Box::new(CryWolf {
            last: None,
            dip_mps,
            std_mps,
        })
    };
    let base = fuel_per_km(&drive(
        &road,
        MpcConfig::default(),
        Box::new(ConstantSpeed::new()),
    ));
    let trusted = drive(&road, trusting, wolf(10.0));
    let banded = drive(&road, shrunk, wolf(10.0));
    let excess = |run: &FollowerRun| fuel_per_km(run) / base - 1.0;
    let text = format!(
        "constant {base:.5} kg/km; false change of {:+} m/s trusted {:+.3} %, with its 10 m/s band {:+.3} %",
        -dip_mps,
        100.0 * excess(&trusted),
        100.0 * excess(&banded)
    );
    eprintln!("{text}");
    for run in [&trusted, &banded] {
        assert_eq!(run.totals.collisions, 0, "{text}");
    }
    (excess(&trusted), excess(&banded), text)
}

fn with_shrink(fall: f64, rise: f64) -> MpcConfig {
    MpcConfig {
        band_shrink_fall: fall,
        band_shrink_rise: rise,
        ..MpcConfig::default()
    }
}

/// Mutation that fails it: `shrink_towards_constant` returning the prediction unchanged (or
/// ignoring `band_shrink_fall`): the follower then acts on the whole false slowdown.
#[test]
fn an_unsure_false_slowdown_costs_a_fraction_of_what_it_costs_when_trusted() {
    let (trusted, banded, text) =
        excess_trusted_and_shrunk(5.0, with_shrink(0.0, 0.0), with_shrink(1.0, 0.0));
    // The premise: acting on the false 5 m/s dips costs fuel (coasting and catching up again),
    // well above the 0.1 % the MPC's coarse grid may move it (tests/mpc.rs).
    assert!(trusted > 0.002, "{text}");
    // A 5 m/s change inside a 10 m/s band keeps at most 25 / (25 + 100) = 1/5 of its size, and the
    // fuel lost to a dip grows at least linearly with it: at most about a fifth of the loss,
    // 0.3 allowing for the radar noise and the MPC's resolution.
    assert!(banded <= 0.3 * trusted, "{text}");
}

/// Mutation that fails it: `band_shrink_rise = 0` in `MpcConfig::default` (or the rise and fall
/// shrinks swapped in `shrink_towards_constant`).
#[test]
fn an_unsure_false_speed_up_costs_a_fraction_of_what_it_costs_when_trusted_by_default() {
    let (trusted, banded, text) =
        excess_trusted_and_shrunk(-5.0, with_shrink(0.0, 0.0), MpcConfig::default());
    // The premise: pulling for false 5 m/s speed-ups costs fuel (the speed bought is braked
    // or coasted away as the gap closes).
    assert!(trusted > 0.002, "{text}");
    // Why speed-ups are shrunk and slowdowns not (`mpc::band`): trusted, the false speed-up
    // costs more than a false slowdown of the same size, whose coasting is pulled back at
    // the engine's efficiency while the speed bought for a speed-up is braked away.
    let (trusted_slowdown, _, slowdown_text) =
        excess_trusted_and_shrunk(5.0, with_shrink(0.0, 0.0), MpcConfig::default());
    assert!(trusted > 2.0 * trusted_slowdown, "{text}; {slowdown_text}");
    // With the default k = 3 a 5 m/s speed-up in a 10 m/s band keeps 25 / (25 + 300) < 1/13 of
    // its size: at most a fifth of the loss, with the margin of the test above.
    assert!(banded <= 0.2 * trusted, "{text}");
}
