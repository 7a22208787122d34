//! `Truck.fmu`: the longitudinal truck plant on a road profile, either self-driven by its own
//! cruise controller (CC+DHSC or LACC, a leader) or driven by engine-torque and brake inputs (a
//! follower plant).

use leadpredict::control::{self, ControllerKind, SetSpeeds, TargetController};
use leadpredict::limits::{MASS_KG, MU, SET_SPEED_MPS};
use leadpredict::road::Road;
use leadpredict::vehicle::{Command, Drafting, Truck, DRY_ASPHALT_MU};

use super::{road_with_end, truck_params, RoadEnd, PAST_ROAD_END_DOC};
use crate::table::*;

pub mod vr {
    pub const TRUCK_PRESET: u32 = 0;
    pub const MASS: u32 = 1;
    pub const CD_A: u32 = 2;
    pub const CONTROLLER: u32 = 3;
    pub const V_CC: u32 = 4;
    pub const V_DHSC: u32 = 5;
    pub const S0: u32 = 6;
    pub const V0: u32 = 7;
    pub const ROAD_FILE: u32 = 8;
    pub const MAX_STEP: u32 = 9;
    pub const ROAD_GRADE_TABLE: u32 = 10;
    pub const MU: u32 = 11;
    pub const PAST_ROAD_END: u32 = 12;

    pub const ENGINE_TORQUE_CMD: u32 = 100;
    pub const BRAKE_FORCE_CMD: u32 = 101;
    pub const GAP_AHEAD: u32 = 102;
    pub const GAP_BEHIND: u32 = 103;

    pub const V: u32 = 200;
    pub const S: u32 = 201;
    pub const GRADE: u32 = 202;
    pub const ELEVATION: u32 = 203;
    pub const GEAR: u32 = 204;
    pub const FUEL_RATE: u32 = 205;
    pub const FUEL_USED: u32 = 206;
    pub const ACCEL: u32 = 207;
    pub const ENGINE_TORQUE: u32 = 208;
    pub const TRACTION_FORCE: u32 = 209;
    pub const BRAKE_FORCE: u32 = 210;
    pub const ENGINE_SPEED: u32 = 211;
}

pub const DEFAULT_ROAD: &str = "vecto301_long_haul_10m.csv";

const VARIABLES: &[Variable] = &[
    string_parameter("truck_preset", vr::TRUCK_PRESET, "vecto40t", "Truck preset: vecto40t (VECTO generic 40 t, 12-speed AMT) or thesis (thesis Table 3.2, one gear)"),
    real_parameter("mass", vr::MASS, 40_000.0, "kg", MASS_KG.0, MASS_KG.1, "Vehicle mass (replaces the preset's)"),
    real_parameter("cd_a", vr::CD_A, 5.6, "m2", 1.0, 15.0, "Drag area c_d A (replaces the preset's)"),
    integer_parameter("past_road_end", vr::PAST_ROAD_END, 0, 0, 2, PAST_ROAD_END_DOC),
    real_parameter("mu", vr::MU, DRY_ASPHALT_MU, "1", MU.0, MU.1, "Tyre-road friction: braking (retarder and service brake) is capped at mu m g"),
    string_parameter("controller", vr::CONTROLLER, "inputs", "Who drives: inputs (a follower plant: engine_torque_cmd and brake_force_cmd drive it), or the truck's own cruise control, cc (CC with downhill speed control) or lacc (look-ahead CC), for a leader"),
    real_parameter("v_cc", vr::V_CC, 80.0 / 3.6, "m/s", SET_SPEED_MPS.0, SET_SPEED_MPS.1, "Cruise set speed v_CC (cc, lacc)"),
    real_parameter("v_dhsc", vr::V_DHSC, 84.0 / 3.6, "m/s", SET_SPEED_MPS.0, SET_SPEED_MPS.1, "Downhill speed control limit v_DHSC, at least v_cc (cc, lacc)"),
    real_parameter("s0", vr::S0, 0.0, "m", -1.0e7, 1.0e7, "Initial position along the road"),
    real_parameter("v0", vr::V0, 80.0 / 3.6, "m/s", 0.0, SET_SPEED_MPS.1, "Initial speed"),
    string_parameter("road_file", vr::ROAD_FILE, DEFAULT_ROAD, "Road profile CSV (columns s_m, grade): a file name inside the FMU's resources/ directory, or an absolute path or file:// URI of the user's own road; ignored when road_grade_table is set"),
    string_parameter("road_grade_table", vr::ROAD_GRADE_TABLE, "", "The road as a parameter instead of road_file: entries s_m,grade separated by semicolons, positions increasing [m], grades as fractions (rise/run), e.g. \"0,0;1000,0.02;1500,-0.01\" (grade 0 from 0 m, 2 % uphill from 1000 m, 1 % downhill from 1500 m; the last grade holds to the end)"),
    real_parameter("max_step", vr::MAX_STEP, 0.1, "s", 1.0e-3, 10.0, "Longest internal step: a communication step is split into equal RK4 steps no longer than this; the cruise controller runs at every internal step"),
    real_input("engine_torque_cmd", vr::ENGINE_TORQUE_CMD, 0.0, "N.m", -1.0e4, 1.0e4, "Requested engine torque when controller = inputs (clipped to [drag torque, full load]; below the drag torque the truck coasts with fuel cut-off)"),
    real_input("brake_force_cmd", vr::BRAKE_FORCE_CMD, 0.0, "N", 0.0, 1.0e6, "Requested brake force at the wheels when controller = inputs (retarder first, then service brake)"),
    real_input("gap_ahead", vr::GAP_AHEAD, -1.0, "m", -1.0e6, 1.0e6, "Bumper-to-bumper gap to the vehicle ahead, for drafting (the drag falls with the gap, leadpredict::vehicle::drafting); negative (default -1) = no vehicle ahead, constant drag"),
    real_input("gap_behind", vr::GAP_BEHIND, -1.0, "m", -1.0e6, 1.0e6, "Bumper-to-bumper gap to the vehicle behind (a close follower cuts this truck's drag a little); negative (default -1) = no vehicle behind"),
    real_output("v", vr::V, "m/s", "Speed"),
    real_output("s", vr::S, "m", "Position along the road"),
    real_output("grade", vr::GRADE, "1", "Road grade (rise/run) at the truck's position"),
    real_output("elevation", vr::ELEVATION, "m", "Road elevation at the truck's position"),
    integer_output("gear", vr::GEAR, "Engaged gear, 1 = lowest"),
    real_output("fuel_rate", vr::FUEL_RATE, "g/s", "Mean fuel flow over the last step"),
    real_output("fuel_used", vr::FUEL_USED, "g", "Fuel used since initialization"),
    real_output("accel", vr::ACCEL, "m/s2", "Mean acceleration over the last internal step"),
    real_output("engine_torque", vr::ENGINE_TORQUE, "N.m", "Engine torque applied at the end of the last step"),
    real_output("traction_force", vr::TRACTION_FORCE, "N", "Engine force at the wheels (negative: engine drag)"),
    real_output("brake_force", vr::BRAKE_FORCE, "N", "Retarder plus service brake force at the end of the last step"),
    real_output("engine_speed", vr::ENGINE_SPEED, "rpm", "Engine speed"),
];

pub static DEFINITION: ModelDefinition = ModelDefinition {
    model_name: "Truck",
    model_identifier: "Truck",
    description: "Longitudinal heavy truck on a road profile (thesis eq. 3.11, RK4), self-driven by CC+DHSC or LACC, or driven by torque and brake inputs",
    variables: VARIABLES,
    default_stop_time: 600.0,
    build,
};

enum Driver {
    Own(Box<dyn TargetController>),
    Inputs,
}

struct TruckModel {
    truck: Truck,
    road: Road,
    driver: Driver,
    max_step: f64,
    fuel_rate: f64,
    road_end: RoadEnd,
    warning: Option<String>,
}

fn build(values: &mut Values, ctx: &BuildContext) -> Result<Box<dyn ModelInstance>, String> {
    let params = truck_params(values, vr::TRUCK_PRESET, vr::MASS, vr::CD_A, vr::MU)?;
    let driver = match values.string(vr::CONTROLLER) {
        "inputs" => Driver::Inputs,
        kind => {
            let kind = match kind {
                "cc" => ControllerKind::Cc,
                "lacc" => ControllerKind::Lacc,
                other => {
                    return Err(format!(
                        "controller = {other:?} refused: use cc, lacc or inputs"
                    ))
                }
            };
            let speeds = SetSpeeds {
                v_cc: values.real(vr::V_CC),
                v_dhsc: values.real(vr::V_DHSC),
            };
            if speeds.v_dhsc < speeds.v_cc {
                return Err(format!(
                    "v_dhsc = {} m/s refused: below v_cc = {} m/s",
                    speeds.v_dhsc, speeds.v_cc
                ));
            }
            Driver::Own(control::make(kind, speeds))
        }
    };
    let (road, road_end) = road_with_end(
        values,
        vr::ROAD_FILE,
        vr::ROAD_GRADE_TABLE,
        vr::PAST_ROAD_END,
        ctx,
    )?;
    let truck = Truck::new(params, values.real(vr::S0), values.real(vr::V0));
    let model = TruckModel {
        truck,
        road,
        driver,
        max_step: values.real(vr::MAX_STEP),
        fuel_rate: 0.0,
        road_end,
        warning: None,
    };
    model.write_outputs(values);
    Ok(Box::new(model))
}

impl TruckModel {
    fn write_outputs(&self, values: &mut Values) {
        let t = &self.truck;
        let last = &t.last;
        values.set_real(vr::V, t.v);
        values.set_real(vr::S, t.s);
        values.set_real(vr::GRADE, self.road.grade(t.s));
        values.set_real(vr::ELEVATION, self.road.elevation(t.s));
        values.set_integer(vr::GEAR, t.gear as i32 + 1);
        values.set_real(vr::FUEL_RATE, self.fuel_rate);
        values.set_real(vr::FUEL_USED, t.fuel_g);
        values.set_real(vr::ACCEL, last.accel_mps2);
        values.set_real(vr::ENGINE_TORQUE, last.engine_torque_nm);
        values.set_real(
            vr::TRACTION_FORCE,
            t.params.k_e(last.gear) * last.engine_torque_nm,
        );
        values.set_real(
            vr::BRAKE_FORCE,
            last.retarder_force_n + last.service_brake_force_n,
        );
        values.set_real(vr::ENGINE_SPEED, t.params.engine_rpm_clamped(t.v, t.gear));
    }
}

/// Number and length of the internal steps of one communication step.
pub fn substeps(h: f64, max_step: f64) -> (usize, f64) {
    // The tolerance keeps h = 1, max_step = 0.1 at 10 steps despite rounding.
    let n = ((h / max_step) - 1e-9).ceil().max(1.0) as usize;
    (n, h / n as f64)
}

impl ModelInstance for TruckModel {
    fn take_warning(&mut self) -> Option<String> {
        self.warning.take()
    }

    fn step(&mut self, values: &mut Values, t: f64, h: f64) -> Result<(), String> {
        let (n, dt) = substeps(h, self.max_step);
        let fuel_before = self.truck.fuel_g;
        let input = Command {
            engine_torque_nm: values.real(vr::ENGINE_TORQUE_CMD),
            brake_force_n: values.real(vr::BRAKE_FORCE_CMD),
        };
        // Gaps are held over the communication step, like the commands.
        let gap = |vr: u32| Some(values.real(vr)).filter(|g| *g >= 0.0);
        self.truck.set_gaps(
            Some(&Drafting::default()),
            gap(vr::GAP_AHEAD),
            gap(vr::GAP_BEHIND),
        );
        for k in 0..n {
            let cmd = match &mut self.driver {
                Driver::Own(c) => c.command(&self.truck, &self.road, t + k as f64 * dt, dt),
                Driver::Inputs => input,
            };
            self.truck.step(&self.road, &cmd, dt);
        }
        self.fuel_rate = (self.truck.fuel_g - fuel_before) / h;
        if let Some(warning) = self.road_end.check(&self.road, self.truck.s)? {
            self.warning = Some(warning);
        }
        if !(self.truck.s.is_finite() && self.truck.v.is_finite()) {
            return Err(format!(
                "the truck state became non-finite (s = {}, v = {})",
                self.truck.s, self.truck.v
            ));
        }
        self.write_outputs(values);
        Ok(())
    }
}
