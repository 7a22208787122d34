//! The in-process reference of the FMU platoon: the same leader -> radar -> follower scenario as
//! the three-FMU platoon (Truck leader, LeadFollower, Truck plant), run by `leadpredict::sim`
//! without the FMI layer. Used by `fmu-reference platoon` (for the Python tests) and by the Rust
//! FMU test.

use std::sync::Arc;

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::follow::{FollowerController, GapAcc};
use leadpredict::mpc::{MpcConfig, MpcFollower};
use leadpredict::road::Road;
use leadpredict::sensor::SensorConfig;
use leadpredict::sim::{run_follower, run_leader, Clock, FollowerRun, FollowerStart, LeaderRun};
use leadpredict::vehicle::{presets, Drafting};

use crate::models::lead_follower::{make_predictor, mpc_config};

/// Start position of the leader [m].
pub const LEADER_S0: f64 = 100.0;
/// Initial bumper-to-bumper gap, the LeadFollower's default desired_gap [m].
pub const GAP0: f64 = 24.0;
/// Initial speed of both trucks, the Truck FMU's default v0 [m/s].
pub const V0: f64 = 80.0 / 3.6;
/// Range of the platoon's radar: the in-process `SensorConfig` default, so the FMU platoon's
/// radar sees what the in-process one sees [m].
pub fn radar_range_m() -> f64 {
    SensorConfig::default().radar_range_m
}

/// The follower controller of the LeadFollower FMU's `follower` parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FollowerKind {
    Mpc,
    Acc,
}

impl FollowerKind {
    /// The value of the LeadFollower FMU's `follower` parameter.
    pub fn parameter(self) -> &'static str {
        match self {
            FollowerKind::Mpc => "mpc",
            FollowerKind::Acc => "acc",
        }
    }
}

/// What the FMU platoon and its in-process reference are compared on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlatoonResult {
    pub leader_fuel_g: f64,
    pub follower_fuel_g: f64,
    pub min_gap_m: f64,
    pub follower_s_end: f64,
    pub follower_v_end: f64,
}

/// Runs the platoon in process: a leader under its own `leader` cruise control starting at
/// [`LEADER_S0`], the follower [`GAP0`] behind it, both at [`V0`], noise-free sensors, the FMUs'
/// default parameters (vecto40t, desired gap 24 m, safe gap 12 m, horizon 150 s, predictor auto),
/// plant step 0.1 s and controller step 1 s (the FMU platoon's communication step). With
/// `drafting` the follower's drag depends on the true gap and its MPC models it (the LeadFollower
/// FMU's `drafting = 1`, the plant Truck fed `gap_ahead`); the leader runs alone either way.
pub fn run_platoon(
    road: &Arc<Road>,
    duration_s: f64,
    leader: ControllerKind,
    follower: FollowerKind,
    drafting: bool,
) -> Result<PlatoonResult, String> {
    let (lead, run) = platoon_runs(road, duration_s, leader, follower, drafting)?;
    let last = run
        .samples
        .last()
        .ok_or("the follower run has no samples")?;
    Ok(PlatoonResult {
        leader_fuel_g: lead.totals.fuel_kg * 1000.0,
        follower_fuel_g: run.totals.totals.fuel_kg * 1000.0,
        min_gap_m: run.totals.min_gap_m,
        follower_s_end: last.own.s,
        follower_v_end: last.own.v,
    })
}

/// The leader and follower runs of [`run_platoon`], every plant step logged (the follower's
/// samples hold exactly the LeadFollower FMU's inputs: own speed and position, radar).
pub fn platoon_runs(
    road: &Arc<Road>,
    duration_s: f64,
    leader: ControllerKind,
    follower: FollowerKind,
    drafting: bool,
) -> Result<(LeaderRun, FollowerRun), String> {
    let drafting = drafting.then(Drafting::default);
    let clock = Clock {
        dt: 0.1,
        duration_s,
        distance_m: f64::INFINITY,
    };
    let params = presets::vecto40t();
    let mut lead_ctl = control::make(leader, SetSpeeds::default());
    let lead = run_leader(
        road,
        params.clone(),
        lead_ctl.as_mut(),
        LEADER_S0,
        V0,
        &clock,
        |_| {},
    );
    let mut controller: Box<dyn FollowerController> = match follower {
        FollowerKind::Mpc => Box::new(MpcFollower::new(
            MpcConfig {
                drafting,
                ..mpc_config(GAP0, 12.0, 150.0, 25.0, 0.0)
            },
            make_predictor("auto", "truck_prior", road, &params, V0, 25.0)?,
            road.clone(),
            &params,
        )),
        FollowerKind::Acc => Box::new(GapAcc::new(GAP0, V0)),
    };
    let sensors = SensorConfig {
        radar_speed_std: 0.0,
        radar_gap_std: 0.0,
        ..SensorConfig::default()
    };
    let start = FollowerStart {
        params,
        gap_m: GAP0,
        v0: V0,
        control_dt: 1.0,
        drafting,
    };
    let run = run_follower(
        road,
        &lead,
        &start,
        controller.as_mut(),
        &sensors,
        0,
        &clock,
    );
    Ok((lead, run))
}
