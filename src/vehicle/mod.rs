//! Longitudinal heavy-truck model: equation (3.11) of the thesis with the equivalent inertia (3.5),
//! a stepped gearbox with a shift strategy, engine torque limits, retarder plus service brake,
//! and fuel from a diesel fuel map.
//!
//! `m_tot(g) dv/dt = k_e(g) T_e - k_a v^2 - k_r cos(alpha(s)) - k_g sin(alpha(s)) - F_brake`
//!
//! Integration: classical 4th-order Runge-Kutta over the state (s, v, fuel, engine work, brake
//! energy) with the commands held over the step (zero-order hold, as a controller sampling at that
//! rate would). The road angle is evaluated at every stage position, so grade changes inside a step
//! are seen. `tests/vehicle.rs` checks convergence between 1 s, 0.1 s and 0.01 s steps.

mod curve;
pub mod drafting;
pub mod fuel_map;
pub mod gearbox;
pub mod presets;

pub use curve::Curve;
pub use drafting::Drafting;
pub use fuel_map::FuelMap;
pub use gearbox::ShiftStrategy;

use crate::road::{Road, Slope};

pub use crate::units::RPM_PER_RAD_S;

/// Tyre-road friction coefficient of dry asphalt: peak values 0.8-0.9, sliding 0.75 (Wong,
/// Theory of Ground Vehicles, Table 1.1); 0.8 is the level an ABS-braked truck holds.
pub const DRY_ASPHALT_MU: f64 = 0.8;

/// Physical parameters of a truck (see `presets` for the thesis' Table 3.2 and VECTO 40 t).
#[derive(Debug, Clone)]
pub struct TruckParams {
    pub name: String,
    /// Vehicle mass m [kg].
    pub mass_kg: f64,
    /// Drag area c_d A [m^2].
    pub cd_a_m2: f64,
    pub air_density: f64,
    /// Rolling resistance coefficient c_r.
    pub c_r: f64,
    pub g: f64,
    pub wheel_radius_m: f64,
    pub final_drive: f64,
    pub eta_final: f64,
    /// Gear ratios, lowest gear first.
    pub gear_ratios: Vec<f64>,
    /// Gearbox efficiency per gear.
    pub gear_efficiency: Vec<f64>,
    /// Total wheel inertia J_w [kg m^2].
    pub wheel_inertia: f64,
    /// Engine (flywheel) inertia J_e [kg m^2].
    pub engine_inertia: f64,
    /// Full-load engine torque [Nm] over engine speed [rpm].
    pub full_load: Curve,
    /// Engine drag (motoring) torque [Nm, negative] over engine speed [rpm]: the torque when coasting in gear.
    pub motoring: Curve,
    pub idle_rpm: f64,
    pub max_rpm: f64,
    /// Auxiliary brake (retarder / exhaust brake) limit as a force at the wheels [N].
    pub retarder_max_force_n: f64,
    /// Speed below which the retarder fades linearly to zero [m/s].
    pub retarder_fade_speed: f64,
    /// Service (friction) brake limit at the wheels [N].
    pub service_brake_max_force_n: f64,
    /// Tyre-road friction coefficient: all braking at the wheels together is limited to
    /// `mu * m * g`, whatever the brakes could give (see [`DRY_ASPHALT_MU`]).
    pub mu: f64,
    pub fuel_map: FuelMap,
    pub shift: ShiftStrategy,
}

impl TruckParams {
    pub fn n_gears(&self) -> usize {
        self.gear_ratios.len()
    }

    pub fn top_gear(&self) -> usize {
        self.n_gears() - 1
    }

    /// k_e of (3.7) in gear `g`: wheel force per engine torque [1/m].
    pub fn k_e(&self, gear: usize) -> f64 {
        self.gear_ratios[gear] * self.final_drive * self.gear_efficiency[gear] * self.eta_final
            / self.wheel_radius_m
    }

    /// k_a of (3.8) [kg/m].
    pub fn k_a(&self) -> f64 {
        0.5 * self.cd_a_m2 * self.air_density
    }

    /// k_r of (3.9) [N].
    pub fn k_r(&self) -> f64 {
        self.c_r * self.mass_kg * self.g
    }

    /// k_g of (3.10) [N].
    pub fn k_g(&self) -> f64 {
        self.mass_kg * self.g
    }

    /// Equivalent inertia (3.5) in gear `g` [kg].
    pub fn m_tot(&self, gear: usize) -> f64 {
        let r2 = self.wheel_radius_m.powi(2);
        let i = self.gear_ratios[gear] * self.final_drive;
        self.mass_kg
            + self.wheel_inertia / r2
            + i * i * self.gear_efficiency[gear] * self.eta_final * self.engine_inertia / r2
    }

    /// Engine speed [rpm] at vehicle speed `v` in gear `g` (not clamped to idle).
    pub fn engine_rpm(&self, v: f64, gear: usize) -> f64 {
        v / self.wheel_radius_m * self.gear_ratios[gear] * self.final_drive * RPM_PER_RAD_S
    }

    /// Engine speed seen by torque limits and the fuel map: the clutch slips below idle.
    pub fn engine_rpm_clamped(&self, v: f64, gear: usize) -> f64 {
        self.engine_rpm(v, gear).clamp(self.idle_rpm, self.max_rpm)
    }

    pub fn max_torque(&self, v: f64, gear: usize) -> f64 {
        self.full_load.eval(self.engine_rpm_clamped(v, gear))
    }

    pub fn coast_torque(&self, v: f64, gear: usize) -> f64 {
        self.motoring.eval(self.engine_rpm_clamped(v, gear))
    }

    /// Resistance force k_a v^2 + k_r cos(alpha) + k_g sin(alpha) [N].
    pub fn resistance(&self, v: f64, alpha: f64) -> f64 {
        self.resistance_on(v, Slope::of_angle(alpha))
    }

    /// [`TruckParams::resistance`] on a slope whose cosine and sine are known (a road bin's).
    pub fn resistance_on(&self, v: f64, slope: Slope) -> f64 {
        self.k_a() * v * v + self.k_r() * slope.cos + self.k_g() * slope.sin
    }

    /// Largest retarder force available at speed `v` [N].
    pub fn retarder_force(&self, v: f64) -> f64 {
        self.retarder_max_force_n * (v / self.retarder_fade_speed).clamp(0.0, 1.0)
    }

    /// Largest braking force the tyres transmit, `mu * m * g` [N].
    pub fn friction_force_limit(&self) -> f64 {
        self.mu.max(0.0) * self.mass_kg * self.g
    }

    /// Largest total brake force (retarder + service) at speed `v` [N], at most what the tyres
    /// transmit.
    pub fn max_brake_force(&self, v: f64) -> f64 {
        (self.retarder_force(v) + self.service_brake_max_force_n).min(self.friction_force_limit())
    }

    /// Largest traction force at speed `v` over all gears the engine speed allows [N].
    pub fn max_traction_force(&self, v: f64) -> f64 {
        (0..self.n_gears())
            .filter(|&g| self.engine_rpm(v, g) <= self.max_rpm)
            .map(|g| self.k_e(g) * self.max_torque(v, g))
            .fold(0.0, f64::max)
    }

    /// Fuel flow [g/s] at speed `v`, gear `g`, engine torque `te` (zero at or below the coast
    /// torque, see [`FuelMap::fuel_g_per_h`]).
    pub fn fuel_rate_gps(&self, v: f64, gear: usize, te: f64) -> f64 {
        let rpm = self.engine_rpm_clamped(v, gear);
        self.fuel_map.fuel_g_per_h(rpm, te, self.motoring.eval(rpm)) / 3600.0
    }

    /// The analytic steady-state speed of (3.11) at constant engine torque `te` in gear `g` on road
    /// angle `alpha`, if one exists: k_e T_e = k_a v^2 + k_r cos(alpha) + k_g sin(alpha).
    pub fn steady_speed(&self, te: f64, gear: usize, alpha: f64) -> Option<f64> {
        let f = self.k_e(gear) * te - self.k_r() * alpha.cos() - self.k_g() * alpha.sin();
        (f > 0.0).then(|| (f / self.k_a()).sqrt())
    }
}

/// What a controller asks of the truck for one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Command {
    /// Requested engine torque [Nm]; clipped to [coast torque, full load]. Use `f64::NEG_INFINITY`
    /// (or any value below the drag torque) to coast in gear with fuel cut-off.
    pub engine_torque_nm: f64,
    /// Requested brake force at the wheels [N, >= 0]; the retarder takes it first, then the service brake.
    pub brake_force_n: f64,
}

impl Command {
    pub fn coast() -> Command {
        Command {
            engine_torque_nm: f64::NEG_INFINITY,
            brake_force_n: 0.0,
        }
    }
}

/// What the truck did over the last step (for logs and summaries).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// Engine torque actually applied at the end of the step [Nm].
    pub engine_torque_nm: f64,
    pub retarder_force_n: f64,
    pub service_brake_force_n: f64,
    pub fuel_rate_gps: f64,
    pub gear: usize,
    pub engine_rpm: f64,
    pub accel_mps2: f64,
}

/// The state of one truck on a road.
#[derive(Debug, Clone)]
pub struct Truck {
    pub params: TruckParams,
    /// Position along the road [m].
    pub s: f64,
    /// Speed [m/s].
    pub v: f64,
    pub gear: usize,
    pub fuel_g: f64,
    /// Positive engine work at the flywheel, the thesis' "energy used" [J].
    pub engine_work_j: f64,
    /// Energy dissipated in retarder and service brakes [J].
    pub brake_energy_j: f64,
    pub last: StepReport,
    /// c_D(gaps) / c_D(alone) from [`Drafting`], set by the loop each step ([`Truck::set_gaps`]).
    pub drag_ratio: f64,
    since_shift_s: f64,
}

#[derive(Clone, Copy)]
struct Applied {
    te: f64,
    retarder: f64,
    service: f64,
}

impl Truck {
    pub fn new(params: TruckParams, s: f64, v: f64) -> Truck {
        let mut t = Truck {
            gear: params.top_gear(),
            params,
            s,
            v,
            fuel_g: 0.0,
            engine_work_j: 0.0,
            brake_energy_j: 0.0,
            last: StepReport::default(),
            drag_ratio: 1.0,
            since_shift_s: f64::INFINITY,
        };
        t.gear = t.params.shift.initial_gear(&t.params, v);
        t.last.gear = t.gear;
        t
    }

    fn applied(&self, v: f64, cmd: &Command) -> Applied {
        let p = &self.params;
        let te = if self.since_shift_s < p.shift.interruption_s {
            0.0 // clutch open during the shift
        } else {
            cmd.engine_torque_nm
                .clamp(p.coast_torque(v, self.gear), p.max_torque(v, self.gear))
        };
        let demand = cmd.brake_force_n.max(0.0);
        // Brakes only dissipate while moving forwards, and the tyres transmit at most mu m g.
        let (retarder, service) = if v > 1e-3 {
            let grip = p.friction_force_limit();
            let r = demand.min(p.retarder_force(v)).min(grip);
            (
                r,
                (demand - r).min(p.service_brake_max_force_n).min(grip - r),
            )
        } else {
            (0.0, 0.0)
        };
        Applied {
            te,
            retarder,
            service,
        }
    }

    /// Derivatives of (s, v, fuel g, work J, brake J).
    fn deriv(&self, road: &Road, s: f64, v: f64, cmd: &Command) -> ([f64; 5], Applied) {
        let p = &self.params;
        let a = self.applied(v, cmd);
        let g = self.gear;
        let mut f = p.k_e(g) * a.te - self.resistance_on(v, road.slope(s)) - a.retarder - a.service;
        if v <= 0.0 && f < 0.0 {
            // A stopped truck does not roll backwards (parking brake holds it).
            f = 0.0;
        }
        let acc = f / p.m_tot(g);
        let omega_e = p.engine_rpm_clamped(v, g) / RPM_PER_RAD_S;
        let fuel = p.fuel_rate_gps(v, g, a.te);
        let work = (a.te * omega_e).max(0.0);
        let brake = (a.retarder + a.service) * v.max(0.0);
        ([v.max(0.0), acc, fuel, work, brake], a)
    }

    /// Advances the truck by `dt` seconds under `cmd` (RK4, commands held over the step).
    pub fn step(&mut self, road: &Road, cmd: &Command, dt: f64) -> StepReport {
        self.since_shift_s += dt;
        if let Some(g) =
            self.params
                .shift
                .select(&self.params, self.gear, self.v, cmd, self.since_shift_s)
        {
            if g != self.gear {
                self.gear = g;
                self.since_shift_s = 0.0;
            }
        }
        let y0 = [self.s, self.v];
        let (k1, _) = self.deriv(road, y0[0], y0[1], cmd);
        let (k2, _) = self.deriv(
            road,
            y0[0] + 0.5 * dt * k1[0],
            y0[1] + 0.5 * dt * k1[1],
            cmd,
        );
        let (k3, _) = self.deriv(
            road,
            y0[0] + 0.5 * dt * k2[0],
            y0[1] + 0.5 * dt * k2[1],
            cmd,
        );
        let (k4, _) = self.deriv(road, y0[0] + dt * k3[0], y0[1] + dt * k3[1], cmd);
        let inc = |i: usize| dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        self.s += inc(0);
        self.v = (self.v + inc(1)).max(0.0);
        self.fuel_g += inc(2);
        self.engine_work_j += inc(3);
        self.brake_energy_j += inc(4);
        let (_, a) = self.deriv(road, self.s, self.v, cmd);
        self.last = StepReport {
            engine_torque_nm: a.te,
            retarder_force_n: a.retarder,
            service_brake_force_n: a.service,
            fuel_rate_gps: inc(2) / dt,
            gear: self.gear,
            engine_rpm: self.params.engine_rpm_clamped(self.v, self.gear),
            accel_mps2: inc(1) / dt,
        };
        self.last
    }

    pub fn k_e(&self) -> f64 {
        self.params.k_e(self.gear)
    }

    /// Sets the drag for the true gaps to the vehicles ahead and behind (None: nobody there);
    /// `model` None turns drafting off (the thesis' model).
    pub fn set_gaps(
        &mut self,
        model: Option<&Drafting>,
        ahead_m: Option<f64>,
        behind_m: Option<f64>,
    ) {
        self.drag_ratio = model.map_or(1.0, |d| d.ratio(ahead_m, behind_m));
    }

    /// Resistance with this truck's current drag ratio [N].
    pub fn resistance(&self, v: f64, alpha: f64) -> f64 {
        self.resistance_on(v, Slope::of_angle(alpha))
    }

    /// [`Truck::resistance`] on a slope whose cosine and sine are known (a road bin's).
    pub fn resistance_on(&self, v: f64, slope: Slope) -> f64 {
        let p = &self.params;
        p.resistance_on(v, slope) + (self.drag_ratio - 1.0) * p.k_a() * v * v
    }

    /// The command that produces the net wheel force `force` [N] in the current gear: traction
    /// when positive; when negative, engine torque down to the drag torque first (a retarding
    /// force smaller than the drag is a partial torque, not full drag) and the brakes for the rest.
    pub fn command_for_force(&self, force: f64) -> Command {
        let k_e = self.k_e();
        let drag = (-k_e * self.coast_torque()).max(0.0);
        if force >= 0.0 || -force <= drag {
            Command {
                engine_torque_nm: force / k_e,
                brake_force_n: 0.0,
            }
        } else {
            Command {
                engine_torque_nm: f64::NEG_INFINITY,
                brake_force_n: -force - drag,
            }
        }
    }

    /// The net wheel force [N] that `cmd` produces now (torque clipped to the engine's limits,
    /// brakes to what the retarder and service brake give at this speed), before the resistance.
    pub fn net_force(&self, cmd: &Command) -> f64 {
        let a = self.applied(self.v, cmd);
        self.k_e() * a.te - a.retarder - a.service
    }

    /// The command that gives acceleration `accel` [m/s^2] on road angle `alpha` per (3.11).
    pub fn command_for_accel(&self, accel: f64, alpha: f64) -> Command {
        let p = &self.params;
        self.command_for_force(p.m_tot(self.gear) * accel + self.resistance(self.v, alpha))
    }

    pub fn max_torque(&self) -> f64 {
        self.params.max_torque(self.v, self.gear)
    }

    pub fn coast_torque(&self) -> f64 {
        self.params.coast_torque(self.v, self.gear)
    }
}
