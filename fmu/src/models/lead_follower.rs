//! `LeadFollower.fmu`: the observer truck's controller. Each communication step it reads its own
//! speed and position and the radar, feeds the leader predictor, and computes engine torque and
//! brake demand for the next step with the predictor + MPC follower (`leadpredict::mpc`) or the
//! constant-gap ACC (`leadpredict::follow::GapAcc`).
//!
//! The controller needs the truck it drives (gear, limits). The FMU keeps a shadow copy of that
//! truck: its position and speed are overwritten by the inputs every step and it is advanced with
//! the same command and internal step as the plant, so it shifts gears as the plant does.

use leadpredict::limits::{
    DEFAULT_DESIRED_GAP_M, DESIRED_GAP_M, MASS_KG, MU, SAFE_GAP_FRACTION, SET_SPEED_MPS,
};
use std::sync::Arc;
use std::time::Instant;

use leadpredict::control::{ControllerKind, SetSpeeds};
use leadpredict::follow::{FollowerController, FollowerInput, GapAcc};
use leadpredict::mpc::{FallbackReason, MpcConfig, MpcFollower, QpStatus};
use leadpredict::predict::prior_fallback::UntrainedFallback;
use leadpredict::predict::{Estimates, Horizon, Observation, Predictor, Trajectory};
use leadpredict::road::Road;
use leadpredict::sensor::{GpsReading, RadarReading};
use leadpredict::vehicle::{Command, Drafting, Truck, TruckParams, DRY_ASPHALT_MU};

use super::truck::{substeps, DEFAULT_ROAD};
use super::{road_with_end, truck_params, RoadEnd, PAST_ROAD_END_DOC};
use crate::table::*;

pub mod vr {
    pub const TRUCK_PRESET: u32 = 0;
    pub const MASS: u32 = 1;
    pub const CD_A: u32 = 2;
    pub const FOLLOWER: u32 = 3;
    pub const PREDICTOR: u32 = 4;
    pub const DESIRED_GAP: u32 = 5;
    pub const SAFE_GAP: u32 = 6;
    pub const HORIZON: u32 = 7;
    pub const V_SET: u32 = 8;
    pub const V_MAX: u32 = 9;
    pub const LEADER_LENGTH: u32 = 10;
    pub const ROAD_FILE: u32 = 11;
    pub const MAX_STEP: u32 = 12;
    pub const DRAFTING: u32 = 13;
    pub const ROAD_GRADE_TABLE: u32 = 14;
    pub const MU: u32 = 15;
    pub const PAST_ROAD_END: u32 = 16;
    pub const UNTRAINED: u32 = 17;

    pub const V_OWN: u32 = 100;
    pub const S_OWN: u32 = 101;
    pub const RADAR_GAP: u32 = 102;
    pub const RADAR_RELATIVE_SPEED: u32 = 103;
    pub const RADAR_TARGET: u32 = 104;

    pub const ENGINE_TORQUE_CMD: u32 = 200;
    pub const BRAKE_FORCE_CMD: u32 = 201;
    pub const ENGINE_TORQUE: u32 = 202;
    pub const TRACTION_FORCE: u32 = 203;
    pub const ACCEL: u32 = 204;
    pub const V_REF: u32 = 205;
    pub const V_LEADER_PRED_10: u32 = 206;
    pub const V_LEADER_PRED_30: u32 = 207;
    pub const V_LEADER_PRED_60: u32 = 208;
    pub const V_LEADER_PRED_150: u32 = 209;
    pub const PREDICTION_VALID: u32 = 210;
    pub const PREDICTOR_TRAINED: u32 = 211;
    pub const V_CC_EST: u32 = 212;
    pub const V_DHSC_EST: u32 = 213;
    pub const BELIEVED_CONTROLLER: u32 = 214;
    pub const MPC_STATUS: u32 = 215;
    pub const FALLBACK: u32 = 216;
    pub const SOLVE_TIME: u32 = 217;
    pub const GEAR: u32 = 218;
}

/// The range of the plant's torque input: a command below the drag torque means "coast".
pub const TORQUE_CMD_LIMIT: f64 = 1.0e4;
pub const BRAKE_CMD_LIMIT: f64 = 1.0e6;
/// Look-ahead times of the predicted leader speed outputs [s].
pub const PREDICTION_TIMES: [(u32, f64); 4] = [
    (vr::V_LEADER_PRED_10, 10.0),
    (vr::V_LEADER_PRED_30, 30.0),
    (vr::V_LEADER_PRED_60, 60.0),
    (vr::V_LEADER_PRED_150, 150.0),
];

const VARIABLES: &[Variable] = &[
    string_parameter("truck_preset", vr::TRUCK_PRESET, "vecto40t", "Own truck preset: vecto40t or thesis"),
    real_parameter("mass", vr::MASS, 40_000.0, "kg", MASS_KG.0, MASS_KG.1, "Own vehicle mass (replaces the preset's)"),
    real_parameter("cd_a", vr::CD_A, 5.6, "m2", 1.0, 15.0, "Own drag area c_d A (replaces the preset's)"),
    real_parameter("mu", vr::MU, DRY_ASPHALT_MU, "1", MU.0, MU.1, "Tyre-road friction: the MPC and its emergency law plan braking up to mu m g (set the plant Truck's mu alike)"),
    string_parameter("follower", vr::FOLLOWER, "mpc", "Controller: mpc (leader predictor + fuel-saving MPC) or acc (constant-gap ACC; the predictor then only feeds the prediction outputs)"),
    string_parameter("predictor", vr::PREDICTOR, "auto", "Leader predictor: auto (an online mix of the CC and LACC predictors, the learned map and constant speed, weighted by their recent errors on the road context ahead: level, climb or descent; it also names the leader's controller), pooled (auto with its errors pooled over the road contexts, the default before 2026-12-25), classifier (the CC or LACC predictor of the controller it names), ensemble, learned, switched_arx, switched_greybox, arx or constant (contextual is accepted as auto)"),
    string_parameter("until_trained", vr::UNTRAINED, "truck_prior", "What the predictor answers until it is trained: truck_prior (a truck made like this one, at v_set until 30 level-road speeds of the leader are seen, then at their median until they make a plateau and at the plateau after, under cruise control with downhill speed control or under look-ahead cruise control, whichever has predicted better; for auto and ensemble also a candidate of their mix) or constant (constant speed, the thesis' fallback)"),
    real_parameter("desired_gap", vr::DESIRED_GAP, DEFAULT_DESIRED_GAP_M, "m", DESIRED_GAP_M.0, DESIRED_GAP_M.1, "Desired bumper-to-bumper gap"),
    real_parameter("safe_gap", vr::SAFE_GAP, 0.0, "m", 0.0, DESIRED_GAP_M.1, "Safe gap, below desired_gap: the MPC's minimum gap and the threshold of its emergency law (0: half the desired gap, as scenario files)"),
    real_parameter("horizon", vr::HORIZON, 150.0, "s", 10.0, 600.0, "Prediction and MPC horizon"),
    real_parameter("v_set", vr::V_SET, 80.0 / 3.6, "m/s", SET_SPEED_MPS.0, SET_SPEED_MPS.1, "ACC speed without a radar target"),
    real_parameter("v_max", vr::V_MAX, 25.0, "m/s", SET_SPEED_MPS.0, SET_SPEED_MPS.1, "MPC speed limit of the own truck"),
    real_parameter("leader_length", vr::LEADER_LENGTH, 0.0, "m", 0.0, 30.0, "Added to the radar gap to place the leader (0: positions are compared directly)"),
    string_parameter("road_file", vr::ROAD_FILE, DEFAULT_ROAD, "Road profile CSV (columns s_m, grade): a file name inside the FMU's resources/ directory, or an absolute path or file:// URI of the user's own road; ignored when road_grade_table is set"),
    string_parameter("road_grade_table", vr::ROAD_GRADE_TABLE, "", "The road as a parameter instead of road_file: entries s_m,grade separated by semicolons, positions increasing [m], grades as fractions (rise/run), e.g. \"0,0;1000,0.02;1500,-0.01\" (grade 0 from 0 m, 2 % uphill from 1000 m, 1 % downhill from 1500 m; the last grade holds to the end)"),
    integer_parameter("past_road_end", vr::PAST_ROAD_END, 0, 0, 2, PAST_ROAD_END_DOC),
    real_parameter("max_step", vr::MAX_STEP, 0.1, "s", 1.0e-3, 10.0, "Internal step of the own-truck model used for gear prediction; set it to the plant's max_step"),
    real_input("v_own", vr::V_OWN, 0.0, "m/s", 0.0, 60.0, "Own speed (GPS)"),
    real_input("s_own", vr::S_OWN, 0.0, "m", -1.0e8, 1.0e8, "Own position along the road (GPS)"),
    integer_parameter("drafting", vr::DRAFTING, 0, 0, 1, "1: the own-truck model and the MPC's prediction model have gap-dependent drag (leadpredict::vehicle::drafting) at the radar gap; feed the plant Truck's gap_ahead too. 0 (default): constant drag, the thesis' model"),
    real_input("radar_gap", vr::RADAR_GAP, 24.0, "m", 0.0, 1000.0, "Radar gap to the leader (ignored without a target)"),
    real_input("radar_relative_speed", vr::RADAR_RELATIVE_SPEED, 0.0, "m/s", -60.0, 60.0, "Radar relative speed, leader minus own (ignored without a target)"),
    boolean_input("radar_target", vr::RADAR_TARGET, true, "Radar target present"),
    real_output("engine_torque_cmd", vr::ENGINE_TORQUE_CMD, "N.m", "Engine torque command for the plant (Truck engine_torque_cmd); -10000 means coast with fuel cut-off"),
    real_output("brake_force_cmd", vr::BRAKE_FORCE_CMD, "N", "Brake force demand at the wheels for the plant (Truck brake_force_cmd)"),
    real_output("engine_torque", vr::ENGINE_TORQUE, "N.m", "The command clipped to the own truck's drag and full-load torque at the current speed"),
    real_output("traction_force", vr::TRACTION_FORCE, "N", "Engine force at the wheels of engine_torque (negative: engine drag)"),
    real_output("accel", vr::ACCEL, "m/s2", "Mean acceleration the command gives over the step (own truck model)"),
    real_output("v_ref", vr::V_REF, "m/s", "Reference speed at the end of the step: the MPC plan's speed (mpc), or the own truck model's speed under the command (acc)"),
    real_output("v_leader_pred_10", vr::V_LEADER_PRED_10, "m/s", "Predicted leader speed 10 s after the last solve, as the MPC used it (capped at what a truck reaches at full traction)"),
    real_output("v_leader_pred_30", vr::V_LEADER_PRED_30, "m/s", "Predicted leader speed 30 s after the last solve, as the MPC used it"),
    real_output("v_leader_pred_60", vr::V_LEADER_PRED_60, "m/s", "Predicted leader speed 60 s after the last solve, as the MPC used it"),
    real_output("v_leader_pred_150", vr::V_LEADER_PRED_150, "m/s", "Predicted leader speed 150 s after the last solve, as the MPC used it (the end of the horizon if shorter)"),
    boolean_output("prediction_valid", vr::PREDICTION_VALID, "A leader prediction exists (the v_leader_pred outputs are 0 otherwise)"),
    boolean_output("predictor_trained", vr::PREDICTOR_TRAINED, "The predictor has learned enough to be trusted (else it predicts constant speed)"),
    real_output("v_cc_est", vr::V_CC_EST, "m/s", "Estimated leader cruise set speed (0: no estimate)"),
    real_output("v_dhsc_est", vr::V_DHSC_EST, "m/s", "Estimated leader downhill speed limit (0: no estimate)"),
    integer_output("believed_controller", vr::BELIEVED_CONTROLLER, "Leader controller the classifier believes in: 0 unknown, 1 CC, 2 LACC"),
    integer_output("mpc_status", vr::MPC_STATUS, "Last QP: -1 none (acc or no solve yet), 0 solved, 1 almost solved, 2 infeasible, 3 iteration limit, 4 numerical error, 5 bad input, 6 solver failure"),
    integer_output("fallback", vr::FALLBACK, "Safety law in charge: 0 none (plan drives), 1 gap below safe, 2 QP failed, 3 target lost, 4 no prediction"),
    real_output("solve_time", vr::SOLVE_TIME, "s", "Wall time of the controller in the last step (QP solve for mpc)"),
    integer_output("gear", vr::GEAR, "Gear of the own truck model, 1 = lowest"),
];

pub static DEFINITION: ModelDefinition = ModelDefinition {
    model_name: "LeadFollower",
    model_identifier: "LeadFollower",
    description: "Fuel-saving follower of a preceding truck: leader speed predictor plus MPC (or constant-gap ACC), from own GPS and radar to engine torque and brake demand",
    variables: VARIABLES,
    default_stop_time: 600.0,
    build,
};

/// The leader predictor named by the `predictor` parameter (`auto`, the online ensemble, which
/// also names the leader's controller, or any name of `leadpredict::predict::make`) with what it
/// answers until trained (the `until_trained` parameter), as a follower made like `own` builds
/// it (`leadpredict::predict::make_for_follower`, as SUMO and scenario files do). The prior's
/// speeds until it has seen the leader's: `SetSpeeds::from_cruise(v_set, v_max)`.
pub fn make_predictor(
    name: &str,
    until_trained: &str,
    road: &Arc<Road>,
    own: &TruckParams,
    v_set: f64,
    v_max: f64,
) -> Result<Box<dyn Predictor>, String> {
    let until_trained: UntrainedFallback = until_trained.parse()?;
    let own_speeds = SetSpeeds::from_cruise(v_set, v_max);
    leadpredict::predict::make_for_follower(name, road.clone(), until_trained, own, own_speeds)
        .map_err(|e| format!("predictor = {name:?} refused: {e}"))
}

/// The MPC settings the FMU's parameters stand for (the other settings keep their defaults).
pub fn mpc_config(
    desired_gap: f64,
    safe_gap: f64,
    horizon_s: f64,
    v_max: f64,
    leader_length: f64,
) -> MpcConfig {
    let defaults = MpcConfig::default();
    MpcConfig {
        desired_gap_m: desired_gap,
        min_gap_fraction: safe_gap / desired_gap,
        leader_length_m: leader_length,
        horizon_s,
        fine_horizon_s: defaults.fine_horizon_s.min(horizon_s),
        v_max_mps: v_max,
        ..defaults
    }
}

enum Follower {
    Mpc(Box<MpcFollower>),
    /// The ACC with a predictor run beside it for the prediction outputs.
    Acc {
        acc: GapAcc,
        predictor: Box<dyn Predictor>,
        prediction: Trajectory,
    },
}

struct LeadFollowerModel {
    follower: Follower,
    road: Arc<Road>,
    shadow: Truck,
    horizon: Horizon,
    leader_length: f64,
    max_step: f64,
    drafting: Option<Drafting>,
    road_end: RoadEnd,
    /// Said once per instance: steps too long for the predictor's model.
    warned_step: bool,
    warning: Option<String>,
}

fn build(values: &mut Values, ctx: &BuildContext) -> Result<Box<dyn ModelInstance>, String> {
    let params = truck_params(values, vr::TRUCK_PRESET, vr::MASS, vr::CD_A, vr::MU)?;
    let (road, road_end) = road_with_end(
        values,
        vr::ROAD_FILE,
        vr::ROAD_GRADE_TABLE,
        vr::PAST_ROAD_END,
        ctx,
    )?;
    let road = Arc::new(road);
    let desired = values.real(vr::DESIRED_GAP);
    let safe = values.real(vr::SAFE_GAP);
    let safe = if safe == 0.0 {
        SAFE_GAP_FRACTION * desired
    } else {
        safe
    };
    if safe >= desired {
        return Err(format!(
            "safe_gap = {safe} m refused: must be below desired_gap = {desired} m"
        ));
    }
    let horizon_s = values.real(vr::HORIZON);
    let leader_length = values.real(vr::LEADER_LENGTH);
    let predictor = make_predictor(
        values.string(vr::PREDICTOR),
        values.string(vr::UNTRAINED),
        &road,
        &params,
        values.real(vr::V_SET),
        values.real(vr::V_MAX),
    )?;
    let drafting = (values.integer(vr::DRAFTING) == 1).then(Drafting::default);
    let follower = match values.string(vr::FOLLOWER) {
        "mpc" => {
            let mut config = mpc_config(
                desired,
                safe,
                horizon_s,
                values.real(vr::V_MAX),
                leader_length,
            );
            config.drafting = drafting;
            config.validate().map_err(|e| e.within("mpc").to_string())?;
            Follower::Mpc(Box::new(MpcFollower::new(
                config,
                predictor,
                road.clone(),
                &params,
            )))
        }
        "acc" => Follower::Acc {
            acc: GapAcc::new(desired, values.real(vr::V_SET)),
            predictor,
            prediction: Trajectory::default(),
        },
        other => return Err(format!("follower = {other:?} refused: use mpc or acc")),
    };
    let shadow = Truck::new(params, values.real(vr::S_OWN), values.real(vr::V_OWN));
    let model = LeadFollowerModel {
        follower,
        road,
        horizon: Horizon {
            length_s: horizon_s,
            dt: 1.0,
        },
        shadow,
        leader_length,
        max_step: values.real(vr::MAX_STEP),
        drafting,
        road_end,
        warned_step: false,
        warning: None,
    };
    // Before the first step there is no command: outputs are zero, except the known state.
    values.set_integer(vr::GEAR, model.shadow.gear as i32 + 1);
    values.set_integer(vr::MPC_STATUS, -1);
    Ok(Box::new(model))
}

fn qp_code(status: Option<QpStatus>) -> i32 {
    match status {
        None => -1,
        Some(QpStatus::Solved) => 0,
        Some(QpStatus::AlmostSolved) => 1,
        Some(QpStatus::Infeasible) => 2,
        Some(QpStatus::MaxIterations) => 3,
        Some(QpStatus::NumericalError) => 4,
        Some(QpStatus::BadInput) => 5,
        Some(QpStatus::SolverPanic) => 6,
    }
}

fn fallback_code(reason: Option<FallbackReason>) -> i32 {
    match reason {
        None => 0,
        Some(FallbackReason::GapBelowSafe) => 1,
        Some(FallbackReason::QpFailed) => 2,
        Some(FallbackReason::TargetLost) => 3,
        Some(FallbackReason::NoPrediction) => 4,
    }
}

fn controller_code(kind: Option<ControllerKind>) -> i32 {
    match kind {
        None => 0,
        Some(ControllerKind::Cc) => 1,
        Some(ControllerKind::Lacc) => 2,
    }
}

impl ModelInstance for LeadFollowerModel {
    fn take_warning(&mut self) -> Option<String> {
        self.warning.take()
    }

    fn step(&mut self, values: &mut Values, t: f64, h: f64) -> Result<(), String> {
        // The learning predictors count samples of their model's period; longer steps give them
        // sparser samples than they assume (shorter ones are thinned, see predict::SampledEvery).
        let period = match self.warned_step {
            false => self.predictor().sample_period_s(),
            true => None,
        };
        if let Some(period) = period {
            if h > 1.5 * period {
                self.warned_step = true;
                self.warning = Some(format!(
                    "communicationStepSize = {h} s is longer than the {period} s samples predictor \
                     {} models: it reads the radar samples as {period} s apart, so its predictions \
                     are wrong; use steps of at most {period} s",
                    self.predictor().name()
                ));
            }
        }
        let gps = GpsReading {
            position_m: values.real(vr::S_OWN),
            speed_mps: values.real(vr::V_OWN),
        };
        let radar = RadarReading {
            target_present: values.boolean(vr::RADAR_TARGET),
            gap_m: values.real(vr::RADAR_GAP),
            relative_speed_mps: values.real(vr::RADAR_RELATIVE_SPEED),
            blind: false,
        };
        let input = FollowerInput { t, gps, radar };
        self.shadow.s = gps.position_m;
        self.shadow.v = gps.speed_mps;
        let gap = radar.target_present.then_some(radar.gap_m);
        self.shadow.set_gaps(self.drafting.as_ref(), gap, None);
        let gear_now = self.shadow.gear;

        let started = Instant::now();
        let (cmd, solve_s) = match &mut self.follower {
            Follower::Mpc(mpc) => {
                let cmd = mpc.command(&input, &self.shadow, &self.road, h);
                (cmd, started.elapsed().as_secs_f64())
            }
            Follower::Acc {
                acc,
                predictor,
                prediction,
            } => {
                if let Some(obs) = Observation::from_radar(t, &gps, &radar, self.leader_length) {
                    predictor.observe(&obs);
                    *prediction = predictor.predict(&self.horizon);
                }
                let cmd = acc.command(&input, &self.shadow, &self.road, h);
                (cmd, started.elapsed().as_secs_f64())
            }
        };
        if cmd.engine_torque_nm.is_nan() || !cmd.brake_force_n.is_finite() {
            return Err(format!(
                "the {} controller returned an invalid command (torque {} N.m, brake {} N)",
                self.follower_name(),
                cmd.engine_torque_nm,
                cmd.brake_force_n
            ));
        }
        let torque_cmd = cmd
            .engine_torque_nm
            .clamp(-TORQUE_CMD_LIMIT, TORQUE_CMD_LIMIT);
        let brake_cmd = cmd.brake_force_n.clamp(0.0, BRAKE_CMD_LIMIT);
        let p = &self.shadow.params;
        let applied = torque_cmd.clamp(
            p.coast_torque(gps.speed_mps, gear_now),
            p.max_torque(gps.speed_mps, gear_now),
        );
        let traction = p.k_e(gear_now) * applied;

        // Advance the own-truck model as the plant will be advanced.
        let plant_cmd = Command {
            engine_torque_nm: torque_cmd,
            brake_force_n: brake_cmd,
        };
        let (n, dt) = substeps(h, self.max_step);
        for _ in 0..n {
            self.shadow.step(&self.road, &plant_cmd, dt);
        }
        let v_model = self.shadow.v;
        if let Some(warning) = self.road_end.check(&self.road, self.shadow.s)? {
            // Keep a step-length warning of the same step.
            self.warning = Some(match self.warning.take() {
                Some(earlier) => format!("{earlier}; {warning}"),
                None => warning,
            });
        }

        let (v_ref, qp, fallback) = match &self.follower {
            Follower::Mpc(mpc) => (
                mpc.reference_speed(t + h).unwrap_or(v_model),
                mpc.status().qp,
                mpc.status().fallback,
            ),
            Follower::Acc { .. } => (v_model, None, None),
        };
        let mut valid = true;
        for (vr_pred, ahead) in PREDICTION_TIMES {
            let v = self.predicted_leader_speed(ahead.min(self.horizon.length_s));
            valid &= v.is_finite();
            values.set_real(vr_pred, if v.is_finite() { v } else { 0.0 });
        }
        let estimates = self.estimates();
        values.set_real(vr::ENGINE_TORQUE_CMD, torque_cmd);
        values.set_real(vr::BRAKE_FORCE_CMD, brake_cmd);
        values.set_real(vr::ENGINE_TORQUE, applied);
        values.set_real(vr::TRACTION_FORCE, traction);
        values.set_real(vr::ACCEL, (v_model - gps.speed_mps) / h);
        values.set_real(vr::V_REF, if v_ref.is_finite() { v_ref } else { v_model });
        values.set_boolean(vr::PREDICTION_VALID, valid);
        values.set_boolean(vr::PREDICTOR_TRAINED, self.predictor().is_trained());
        values.set_real(vr::V_CC_EST, estimates.v_cc.unwrap_or(0.0));
        values.set_real(vr::V_DHSC_EST, estimates.v_dhsc.unwrap_or(0.0));
        values.set_integer(
            vr::BELIEVED_CONTROLLER,
            controller_code(estimates.controller),
        );
        values.set_integer(vr::MPC_STATUS, qp_code(qp));
        values.set_integer(vr::FALLBACK, fallback_code(fallback));
        values.set_real(vr::SOLVE_TIME, solve_s);
        values.set_integer(vr::GEAR, gear_now as i32 + 1);
        Ok(())
    }
}

impl LeadFollowerModel {
    fn follower_name(&self) -> &'static str {
        match &self.follower {
            Follower::Mpc(m) => m.name(),
            Follower::Acc { acc, .. } => acc.name(),
        }
    }

    fn predictor(&self) -> &dyn Predictor {
        match &self.follower {
            Follower::Mpc(m) => m.predictor(),
            Follower::Acc { predictor, .. } => predictor.as_ref(),
        }
    }

    fn estimates(&self) -> Estimates {
        self.predictor().estimates()
    }

    /// Predicted leader speed `ahead` seconds after the last observation (NaN without one).
    fn predicted_leader_speed(&self, ahead: f64) -> f64 {
        match &self.follower {
            Follower::Mpc(m) => m.predicted_leader_speed(ahead),
            Follower::Acc { prediction, .. } => match prediction.t.first() {
                Some(&t0) => prediction.speed_at(t0 + ahead),
                None => f64::NAN,
            },
        }
    }
}
