//! `MpcFollower`: the core's predictor + MPC follower with a model of its own truck, fed the
//! own state and the radar each control step, as the LeadFollower FMU is.

use std::sync::Arc;

use leadpredict::control::SetSpeeds;
use leadpredict::follow::{FollowerController, FollowerInput};
use leadpredict::mpc::{self, MpcConfig};
use leadpredict::predict::{self, prior_fallback::UntrainedFallback};
use leadpredict::sensor::{GpsReading, RadarReading};
use leadpredict::vehicle::{presets, Command, Drafting, Truck, TruckParams};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::convert::{array, from_py, to_py};
use crate::py_err;
use crate::road::Road;

/// The MPC follower of the truck ahead. `config` is a dict or TOML text with the fields of
/// `MpcConfig` (the `[mpc]` table of a scenario file, plus `desired_gap_m`); unknown or
/// out-of-range fields are refused naming the field.
#[pyclass(unsendable, module = "leadpredict._core")]
pub struct MpcFollower {
    inner: mpc::MpcFollower,
    road: Arc<leadpredict::road::Road>,
    /// The own truck as the plant will drive it: its gear follows the commands. Built at the
    /// first command, in the gear for that speed (as the FMU's at its initial state).
    shadow: Option<Truck>,
    params: TruckParams,
    drafting: Option<Drafting>,
    max_step_s: f64,
}

fn config_of(config: Option<&Bound<'_, PyAny>>) -> anyhow::Result<MpcConfig> {
    let Some(config) = config else {
        return Ok(MpcConfig::default());
    };
    if let Ok(text) = config.cast::<PyString>() {
        let text = text.to_str()?;
        return toml::from_str(text).map_err(|e| anyhow::anyhow!("config: {e}"));
    }
    from_py(config).map_err(|e| anyhow::anyhow!("config: {e}"))
}

#[pymethods]
impl MpcFollower {
    /// `until_trained`: what the predictor answers before it is trained, `truck_prior` (the
    /// default, as in scenario files, SUMO and the FMU: a truck made like this one at 80 km/h,
    /// its downhill cap 4 km/h above, at most the config's `v_max_mps`, until the leader's
    /// level-road speed is seen) or `constant`.
    #[new]
    #[pyo3(signature = (road, config = None, predictor = "auto", truck = "vecto40t",
                        mass_kg = None, drafting = false, max_step_s = 0.1,
                        until_trained = "truck_prior"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        road: &Road,
        config: Option<&Bound<'_, PyAny>>,
        predictor: &str,
        truck: &str,
        mass_kg: Option<f64>,
        drafting: bool,
        max_step_s: f64,
        until_trained: &str,
    ) -> PyResult<MpcFollower> {
        let mut config = config_of(config).map_err(py_err)?;
        let drafting = drafting.then(Drafting::default);
        config.drafting = drafting;
        config
            .validate()
            .map_err(|e| py_err(anyhow::anyhow!("config: {}", e.within("mpc"))))?;
        let mut params = presets::by_name(truck).ok_or_else(|| {
            py_err(anyhow::anyhow!(
                "unknown truck preset `{truck}`; valid names: thesis, vecto40t"
            ))
        })?;
        if let Some(m) = mass_kg {
            if !(m.is_finite() && m > 0.0) {
                return Err(py_err(anyhow::anyhow!("mass_kg must be positive, got {m}")));
            }
            params.mass_kg = m;
        }
        if !(max_step_s.is_finite() && max_step_s > 0.0) {
            return Err(py_err(anyhow::anyhow!(
                "max_step_s must be positive, got {max_step_s}"
            )));
        }
        let until_trained: UntrainedFallback = until_trained
            .parse()
            .map_err(|e: String| py_err(anyhow::anyhow!(e)))?;
        // As the FMU at its default v_set: the prior's speeds until it has seen the leader's.
        let own_speeds = SetSpeeds::from_cruise(SetSpeeds::default().v_cc, config.v_max_mps);
        let predictor = predict::make_for_follower(
            predictor,
            road.inner.clone(),
            until_trained,
            &params,
            own_speeds,
        )
        .map_err(|e| py_err(anyhow::anyhow!(e)))?;
        Ok(MpcFollower {
            inner: mpc::MpcFollower::new(config, predictor, road.inner.clone(), &params),
            road: road.inner.clone(),
            shadow: None,
            params,
            drafting,
            max_step_s,
        })
    }

    /// One control step at time `t` [s]: own position [m] and speed [m/s], the radar's gap [m]
    /// and relative speed [m/s] (None: no target), held for `dt_s`. Returns a dict:
    /// `engine_torque_nm`, `brake_force_n` (the commands for the truck; a torque of -inf asks
    /// for the engine's full drag torque, coasting in gear), `gear` (1 = lowest,
    /// as the own-truck model shifts), `speed_after_mps` (the own-truck model's speed after
    /// `dt_s` under these commands: what to ask a traffic simulator for), `status` (the MPC
    /// status) and `plan` (the last plan:
    /// arrays `t`, `v`, `gap`, `traction_n`, `brake_n`, or None).
    #[pyo3(signature = (t, position_m, speed_mps, gap_m = None, relative_speed_mps = None,
                        dt_s = 1.0))]
    #[allow(clippy::too_many_arguments)]
    fn command<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        position_m: f64,
        speed_mps: f64,
        gap_m: Option<f64>,
        relative_speed_mps: Option<f64>,
        dt_s: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(py_err(anyhow::anyhow!("dt_s must be positive, got {dt_s}")));
        }
        let radar = match (gap_m, relative_speed_mps) {
            (Some(gap_m), Some(relative_speed_mps)) => RadarReading {
                target_present: true,
                gap_m,
                relative_speed_mps,
                blind: false,
            },
            // No target: nothing ahead in range (as the FMU's radar input, never "blind").
            (None, None) => RadarReading {
                target_present: false,
                gap_m: f64::NAN,
                relative_speed_mps: f64::NAN,
                blind: false,
            },
            _ => {
                return Err(py_err(anyhow::anyhow!(
                    "give both gap_m and relative_speed_mps, or neither (no radar target)"
                )))
            }
        };
        let gps = GpsReading {
            position_m,
            speed_mps,
        };
        let input = FollowerInput { t, gps, radar };
        let shadow = self
            .shadow
            .get_or_insert_with(|| Truck::new(self.params.clone(), position_m, speed_mps));
        shadow.s = position_m;
        shadow.v = speed_mps;
        let gap = radar.target_present.then_some(radar.gap_m);
        shadow.set_gaps(self.drafting.as_ref(), gap, None);
        let gear = shadow.gear;
        let (inner, road) = (&mut self.inner, &self.road);
        let shadow = &*shadow;
        let cmd = py.detach(|| inner.command(&input, shadow, road, dt_s));
        // The own-truck model advances as the plant will, so that its gear follows.
        let n = ((dt_s / self.max_step_s) - 1e-9).ceil().max(1.0) as usize;
        let plant_cmd = Command {
            engine_torque_nm: cmd.engine_torque_nm,
            brake_force_n: cmd.brake_force_n.max(0.0),
        };
        let shadow = self.shadow.as_mut().expect("built above");
        for _ in 0..n {
            shadow.step(&self.road, &plant_cmd, dt_s / n as f64);
        }
        let speed_after = shadow.v;
        let d = PyDict::new(py);
        d.set_item("engine_torque_nm", cmd.engine_torque_nm)?;
        d.set_item("speed_after_mps", speed_after)?;
        d.set_item("brake_force_n", cmd.brake_force_n)?;
        d.set_item("gear", gear + 1)?;
        d.set_item("status", to_py(py, self.inner.status())?)?;
        d.set_item("plan", self.plan(py)?)?;
        Ok(d)
    }

    /// The last plan (see `command`), or None.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(plan) = self.inner.plan() else {
            return Ok(None);
        };
        let q = &plan.qp;
        let d = PyDict::new(py);
        d.set_item(
            "t",
            array(py, q.tau.iter().map(|tau| plan.t0 + tau).collect()),
        )?;
        d.set_item("v", array(py, q.v.clone()))?;
        d.set_item("gap", array(py, q.gap.clone()))?;
        d.set_item("traction_n", array(py, q.traction_n.clone()))?;
        d.set_item("brake_n", array(py, q.brake_n.clone()))?;
        Ok(Some(d))
    }

    /// Fuel of the own-truck model over every command so far [g] (our VECTO map along the
    /// speeds it was given).
    #[getter]
    fn fuel_g(&self) -> f64 {
        self.shadow.as_ref().map_or(0.0, |t| t.fuel_g)
    }

    /// The leader's controller the follower's predictor believes in, or None.
    #[getter]
    fn believed_controller(&self) -> Option<&'static str> {
        self.inner
            .predictor()
            .estimates()
            .controller
            .map(|c| c.as_str())
    }

    /// Predicted leader speed `ahead_s` after the last solve [m/s] (NaN before one).
    fn predicted_leader_speed(&self, ahead_s: f64) -> f64 {
        self.inner.predicted_leader_speed(ahead_s)
    }

    /// The config in force, as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.inner.config())
    }

    /// Wall time of every QP solve so far [ms].
    fn solve_times_ms<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, self.inner.solve_times_ms().to_vec())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MpcFollower>()
}
