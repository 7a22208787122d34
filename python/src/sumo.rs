//! SUMO scenarios for TraCI scripts: `leadpredict-sumo`'s scenario file (`SumoScenario`) and
//! its controlled trucks (`SumoTruck`), so that a script stepping SUMO through libsumo drives
//! SUMO's trucks exactly as the Rust plugin does: the same truck model and mass, the same
//! controller behind the same safety layer (CC/LACC leaders with their ACC, MPC followers
//! restarted on a new radar target), the same sensor noise seeds and the same slope map.
//!
//! The per-truck step mirrors `sumo_plugin/src/controlled.rs` (`Controlled::read` and
//! `advance`) with the readings given by the script instead of read through the plugin's libsumo
//! shim: the extension cannot call SUMO itself, since a TraCI script's `libsumo` module carries
//! its own copy of SUMO.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use leadpredict::follow::{FollowerController, FollowerInput, SafetyLayer};
use leadpredict::road::Road;
use leadpredict::sensor::Sensors;
use leadpredict::vehicle::{Command, Drafting, Truck};
use leadpredict_sumo::config::{Config, TypeControl};
use leadpredict_sumo::runner::{seed_for, Runner};
use leadpredict_sumo::{Brain, RouteGeometry};
use pyo3::prelude::*;

use crate::py_err;

/// One edge's rightmost lane as a TraCI client gives it: length [m] and 3D shape points.
type LaneData = (f64, Vec<(f64, f64, f64)>);

/// Slack on "the next control time is due" [s], as the plugin's.
const CONTROL_TIME_SLACK_S: f64 = 1e-9;

/// A scenario file of `leadpredict-sumo` (the TOML `leadpredict-sumo run` takes), read and
/// checked as the plugin reads it (errors carry its messages, naming the file and field).
#[pyclass(frozen, module = "leadpredict._core")]
pub struct SumoScenario {
    config: Config,
    /// The controlled vTypes' `mass` in the route files.
    route_masses: BTreeMap<String, f64>,
    /// MPC followers started so far, shared by the trucks of this scenario (the plugin's round
    /// robin of QP solve phases).
    new_followers: Arc<AtomicUsize>,
}

#[pymethods]
impl SumoScenario {
    /// Reads a scenario file; `seed` and `end_s` override the file's as `leadpredict-sumo run
    /// --seed/--end` do (the seed also becomes SUMO's traffic seed in `sumo_args`).
    #[staticmethod]
    #[pyo3(signature = (path, seed = None, end_s = None))]
    fn from_toml(path: PathBuf, seed: Option<u64>, end_s: Option<f64>) -> PyResult<SumoScenario> {
        let mut config = Config::from_file(&path).map_err(py_err)?;
        if let Some(seed) = seed {
            config.seed = seed;
            config.sumo_args.extend(["--seed".into(), seed.to_string()]);
        }
        if end_s.is_some() {
            config.end_s = end_s;
        }
        let route_masses = config.route_masses().map_err(py_err)?;
        Ok(SumoScenario {
            config,
            route_masses,
            new_followers: Arc::new(AtomicUsize::new(0)),
        })
    }

    /// SUMO's command line without the binary: the plugin's (`-c SUMOCFG --no-step-log true`,
    /// the file's `sumo_args`, the seed given to `from_toml`).
    fn sumo_args(&self) -> PyResult<Vec<String>> {
        Runner::new(self.config.clone()).sumo_args().map_err(py_err)
    }

    /// The simulated time the run stops at [s]: `end_s`, else the .sumocfg's end, else None.
    #[getter]
    fn end_s(&self) -> Option<f64> {
        self.config.end_time_s()
    }

    /// Seed of the trucks' sensor noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.config.seed
    }

    /// How far ahead SUMO is asked for a leader [m].
    #[getter]
    fn radar_range_m(&self) -> f64 {
        self.config.radar_range_m
    }

    /// Period of the controllers [s].
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.config.control_period_s
    }

    /// Whether the trucks' drag depends on the gaps ahead and behind (then give `SumoTruck.step`
    /// the gap behind too).
    #[getter]
    fn drafting(&self) -> bool {
        self.config.drafting
    }

    /// The controller of vType `vtype` (`cc`, `lacc`, `acc`, `mpc`), or None: SUMO drives it.
    fn controller(&self, vtype: &str) -> Option<&'static str> {
        self.config.types.get(vtype).map(TypeControl::name)
    }

    /// The route `name` from each edge's rightmost lane: `lanes` = one `(length [m], 3D shape
    /// [(x, y, z), ...])` per edge, `offsets` = SUMO's driving distance from the route start to
    /// each edge's start [m]. The slope map is the plugin's.
    fn route(
        &self,
        name: &str,
        edges: Vec<String>,
        lanes: Vec<LaneData>,
        offsets: Vec<f64>,
    ) -> PyResult<SumoRoute> {
        let lanes: Vec<(f64, Vec<[f64; 3]>)> = lanes
            .into_iter()
            .map(|(length, shape)| {
                (
                    length,
                    shape.into_iter().map(|(x, y, z)| [x, y, z]).collect(),
                )
            })
            .collect();
        let geometry = RouteGeometry::from_lanes(name, &edges, &lanes, offsets).map_err(py_err)?;
        Ok(SumoRoute {
            geometry: Arc::new(geometry),
        })
    }

    /// A truck of the controlled vType `vtype` that departed at `t` [s] on `route` (route index,
    /// road id and lane position as SUMO reports them) at `speed_mps`. Its sensor noise is seeded
    /// from the scenario's seed and `vehicle_id`, as in the plugin.
    #[allow(clippy::too_many_arguments)]
    fn truck(
        &self,
        vehicle_id: &str,
        vtype: &str,
        route: &SumoRoute,
        t: f64,
        route_index: i32,
        road_id: &str,
        lane_position_m: f64,
        speed_mps: f64,
    ) -> PyResult<SumoTruck> {
        let cfg = &self.config;
        let control = cfg.types.get(vtype).ok_or_else(|| {
            py_err(anyhow::anyhow!(
                "{}: vType `{vtype}` is not controlled (no [types.{vtype}])",
                cfg.source.display()
            ))
        })?;
        let geometry = Arc::clone(&route.geometry);
        let road = geometry.road();
        let params = cfg.truck_params(vtype, &self.route_masses);
        let s = geometry.position(route_index.max(0) as usize, road_id, lane_position_m);
        // The plugin's own choice of controller (a runner of this file, not run).
        let brain = Runner::new(cfg.clone())
            .brain(vtype, control, &road, &params)
            .map_err(py_err)?;
        let drafting = cfg.drafting.then(Drafting::default);
        Ok(SumoTruck {
            controller: control.name(),
            start_s: s,
            truck: Truck::new(params, s, speed_mps),
            road,
            geometry,
            brain: SafetyLayer::new(brain),
            sensors: Sensors::new(cfg.sensor.clone(), seed_for(cfg.seed, vehicle_id)),
            cmd: Command::coast(),
            next_control_t: t,
            control_period_s: cfg.control_period_s,
            leader: None,
            drafting,
            new_followers: Arc::clone(&self.new_followers),
        })
    }
}

/// One route of a SUMO scenario: route positions and the slope map (`road`).
#[pyclass(frozen, module = "leadpredict._core")]
pub struct SumoRoute {
    geometry: Arc<RouteGeometry>,
}

#[pymethods]
impl SumoRoute {
    /// Distance along the route [m] of a vehicle SUMO reports at (route index, road id, lane
    /// position).
    fn position(&self, route_index: i32, road_id: &str, lane_position_m: f64) -> f64 {
        self.geometry
            .position(route_index.max(0) as usize, road_id, lane_position_m)
    }

    /// Route length [m].
    #[getter]
    fn length(&self) -> f64 {
        self.geometry.length()
    }

    /// The slope map along the route.
    #[getter]
    fn road(&self) -> crate::road::Road {
        crate::road::Road {
            inner: self.geometry.road(),
        }
    }
}

/// A truck of a controlled vType: our truck model driven by the scenario's controller. Each
/// SUMO step, give it what SUMO reports (`step`) and ask SUMO for the speed it returns.
#[pyclass(unsendable, module = "leadpredict._core")]
pub struct SumoTruck {
    controller: &'static str,
    start_s: f64,
    truck: Truck,
    road: Arc<Road>,
    geometry: Arc<RouteGeometry>,
    brain: SafetyLayer<Brain>,
    sensors: Sensors,
    cmd: Command,
    next_control_t: f64,
    control_period_s: f64,
    /// SUMO id of the radar target.
    leader: Option<String>,
    drafting: Option<Drafting>,
    new_followers: Arc<AtomicUsize>,
}

#[pymethods]
impl SumoTruck {
    /// One SUMO step of `dt_s` at time `t` [s]: the speed SUMO drove [m/s], the truck's place
    /// on its route (route index, road id, lane position), the vehicle ahead in radar range as
    /// `(id, bumper-to-bumper gap [m], its speed [m/s], its length [m])` or None, and the
    /// bumper-to-bumper gap to the vehicle behind [m] (within 100 m, for drafting) or None.
    /// Runs the controller when due (commands held in between) and the truck model over `dt_s`;
    /// returns the model's new speed [m/s], the one to ask SUMO for (`setSpeed`).
    #[pyo3(signature = (t, dt_s, speed_mps, route_index, road_id, lane_position_m,
                        leader = None, gap_behind_m = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        t: f64,
        dt_s: f64,
        speed_mps: f64,
        route_index: i32,
        road_id: &str,
        lane_position_m: f64,
        leader: Option<(String, f64, f64, f64)>,
        gap_behind_m: Option<f64>,
    ) -> PyResult<f64> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(py_err(anyhow::anyhow!("dt_s must be positive, got {dt_s}")));
        }
        self.truck.v = speed_mps;
        self.truck.s =
            self.geometry
                .position(route_index.max(0) as usize, road_id, lane_position_m);
        let truth = leader
            .as_ref()
            .map(|(_, gap_m, v_leader, _)| (*gap_m, v_leader - speed_mps));
        if let Some(d) = self.drafting {
            self.truck
                .set_gaps(Some(&d), truth.map(|(gap, _)| gap), gap_behind_m);
        }
        let leader_id = leader.as_ref().map(|(id, ..)| id.clone());
        if leader_id != self.leader {
            if let Brain::Mpc(m) = &mut self.brain.inner {
                let length = leader.as_ref().map(|(.., length)| *length);
                // The plugin's round robin over the solve phases (see its controlled.rs).
                let started = self.new_followers.load(Ordering::Relaxed);
                let phase = started % m.solve_phases(self.control_period_s);
                self.new_followers
                    .store(started + usize::from(length.is_some()), Ordering::Relaxed);
                m.retarget(length, phase as f64 * self.control_period_s);
            }
            self.leader = leader_id;
        }
        let radar = self.sensors.radar(t, dt_s, truth);
        let gps = self.sensors.gps(self.truck.s, self.truck.v);
        let period = self.control_period_s;
        let (brain, truck, road, cmd) =
            (&mut self.brain, &mut self.truck, &self.road, &mut self.cmd);
        let next = &mut self.next_control_t;
        py.detach(|| {
            if t + CONTROL_TIME_SLACK_S >= *next {
                *next += period;
                *cmd = brain.command(&FollowerInput { t, gps, radar }, truck, road, period);
            }
            truck.step(road, cmd, dt_s);
        });
        Ok(self.truck.v)
    }

    /// Runs a pending QP solve (followers with `solve_latency_s` > 0), e.g. before stepping
    /// SUMO, as the plugin does while SUMO steps.
    fn solve_pending(&mut self, py: Python<'_>) {
        if let Brain::Mpc(m) = &mut self.brain.inner {
            if m.has_pending_solve() {
                py.detach(|| m.solve_pending());
            }
        }
    }

    /// `cc`, `lacc`, `acc` or `mpc`.
    #[getter]
    fn controller(&self) -> &'static str {
        self.controller
    }

    /// Fuel of the truck model so far (our VECTO map) [g].
    #[getter]
    fn fuel_g(&self) -> f64 {
        self.truck.fuel_g
    }

    /// Distance driven since departure [m].
    #[getter]
    fn distance_m(&self) -> f64 {
        self.truck.s - self.start_s
    }

    /// Brake energy (retarder and service brake) so far [J].
    #[getter]
    fn brake_energy_j(&self) -> f64 {
        self.truck.brake_energy_j
    }

    /// Control steps in which the safety layer overrode the controller.
    #[getter]
    fn safety_interventions(&self) -> u32 {
        self.brain.interventions()
    }

    /// Gear of the truck model (1 = lowest).
    #[getter]
    fn gear(&self) -> usize {
        self.truck.gear + 1
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SumoScenario>()?;
    m.add_class::<SumoRoute>()?;
    m.add_class::<SumoTruck>()
}
