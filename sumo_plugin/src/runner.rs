//! The co-simulation loop: every controlled truck runs leadpredict's truck model and controller,
//! SUMO moves it at the model's speed (`setSpeed` each step) among SUMO's own traffic.
//!
//! Per SUMO step ([`Run::step`]): step SUMO while the pending QP solves run on the other workers;
//! take arrivals, collisions and departures; read each controlled truck's route position, speed
//! and leader from SUMO (if SUMO did not drive the speed we asked for, its safe-speed check
//! intervened: the model takes SUMO's speed and the event is counted); run the controllers
//! (every control period, commands held in between) and truck models in parallel; push the
//! model's new speeds to SUMO.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use leadpredict::control::{self, ControllerKind, SetSpeeds};
use leadpredict::follow::time_gap_acc::DEFAULT_STANDSTILL_GAP_M;
use leadpredict::follow::{CruiseWithAcc, FollowerController, RetargetingMpc, TimeGapAcc};
use leadpredict::mpc::MpcConfig;
use leadpredict::road::Road;
use leadpredict::sensor::Sensors;
use leadpredict::sysid::stats;
use leadpredict::units;
use leadpredict::vehicle::{Drafting, Truck, TruckParams};
use rayon::prelude::*;
use serde::Serialize;

use crate::config::{Config, TypeControl};
use crate::controlled::{Brain, Controlled, Reading};
use crate::route::RouteGeometry;
use crate::summary::{thread_cpu_s, CollisionRecord, RunSummary, Timing, TruckSummary};
use crate::sumo::{Sumo, SumoError};

/// Slack on "the control period is not shorter than the SUMO step" [s] (float step lengths).
const PERIOD_SLACK_S: f64 = 1e-9;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("SUMO: {0}")]
    Sumo(#[from] SumoError),
    #[error("{0}")]
    Setup(String),
    #[error("{file}: {source}")]
    Output {
        file: PathBuf,
        source: std::io::Error,
    },
}

/// Builds a follower controller for an `acc` vehicle type (`mpc` types get a
/// [`RetargetingMpc`]); replace it with [`Runner::with_follower_factory`] to try another gap
/// controller. Every follower runs behind the core's `SafetyLayer`.
pub type FollowerFactory = Box<
    dyn Sync
        + Fn(
            &str,
            &TypeControl,
            &Arc<Road>,
            &TruckParams,
        ) -> Result<Box<dyn FollowerController>, String>,
>;

/// The default follower factory: `acc` only.
pub fn default_follower(
    vtype: &str,
    control: &TypeControl,
    _road: &Arc<Road>,
    _params: &TruckParams,
) -> Result<Box<dyn FollowerController>, String> {
    match *control {
        TypeControl::Acc {
            time_gap_s,
            standstill_gap_m,
            free_speed_kmh,
            max_speed_kmh,
        } => Ok(Box::new(TimeGapAcc::new(
            time_gap_s,
            standstill_gap_m,
            units::kmh(free_speed_kmh),
            units::kmh(max_speed_kmh),
        ))),
        _ => Err(format!(
            "[types.{vtype}]: {} is not a follower controller",
            control.name()
        )),
    }
}

/// A stable per-vehicle sensor seed (FNV-1a of the id over the scenario's seed).
pub fn seed_for(base: u64, id: &str) -> u64 {
    const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const FNV_PRIME: u64 = 0x0100_0000_01b3;
    id.bytes().fold(FNV_OFFSET ^ base, |h, b| {
        (h ^ b as u64).wrapping_mul(FNV_PRIME)
    })
}

/// Runs a scenario.
pub struct Runner {
    pub config: Config,
    follower_factory: FollowerFactory,
    /// Extra SUMO options (e.g. output files), appended after the config's.
    pub extra_sumo_args: Vec<String>,
    /// Per-step trace of every controlled truck (CSV), if set.
    pub trace: Option<PathBuf>,
}

#[derive(Serialize)]
struct TraceRow<'a> {
    t: f64,
    id: &'a str,
    s_m: f64,
    v_mps: f64,
    v_asked_mps: f64,
    gear: usize,
    grade: f64,
    leader: &'a str,
    gap_m: Option<f64>,
    v_leader_mps: Option<f64>,
    engine_torque_nm: f64,
    brake_force_n: f64,
    fuel_model_gps: f64,
    fuel_sumo_gps: f64,
    /// MPC followers: predicted leader speed 5 s and 30 s ahead, reference speed, safety law.
    pred_v5_mps: f64,
    pred_v30_mps: f64,
    v_ref_mps: f64,
    fallback: bool,
}

impl Runner {
    pub fn new(config: Config) -> Runner {
        Runner {
            config,
            follower_factory: Box::new(default_follower),
            extra_sumo_args: Vec::new(),
            trace: None,
        }
    }

    pub fn with_follower_factory(mut self, factory: FollowerFactory) -> Runner {
        self.follower_factory = factory;
        self
    }

    /// The controller of a truck of `vtype` (also the Python package's, for TraCI scripts).
    pub fn brain(
        &self,
        vtype: &str,
        control: &TypeControl,
        road: &Arc<Road>,
        params: &TruckParams,
    ) -> Result<Brain, RunError> {
        Ok(match *control {
            TypeControl::Cc { acc_time_gap_s, .. } | TypeControl::Lacc { acc_time_gap_s, .. } => {
                let speeds = control.set_speeds().expect("targets have set speeds");
                let kind = if matches!(control, TypeControl::Cc { .. }) {
                    ControllerKind::Cc
                } else {
                    ControllerKind::Lacc
                };
                Brain::Follower(Box::new(CruiseWithAcc {
                    cruise: control::make(kind, speeds),
                    acc: TimeGapAcc::new(
                        acc_time_gap_s,
                        DEFAULT_STANDSTILL_GAP_M,
                        speeds.v_cc,
                        speeds.v_dhsc,
                    ),
                }))
            }
            TypeControl::Mpc {
                ref predictor,
                ref predictor_behind_mpc,
                until_trained,
                free_speed_kmh,
                max_speed_kmh,
                ref mpc,
            } => {
                let setup = |e: String| RunError::Setup(format!("[types.{vtype}]: {e}"));
                let mut m = RetargetingMpc::new(
                    predictor,
                    MpcConfig {
                        drafting: self.config.drafting.then(Drafting::default),
                        ..(**mpc).clone()
                    },
                    SetSpeeds {
                        v_cc: units::kmh(free_speed_kmh),
                        v_dhsc: units::kmh(max_speed_kmh),
                    },
                    Arc::clone(road),
                    params.clone(),
                )
                .map_err(setup)?
                .with_until_trained(until_trained);
                if let Some(name) = predictor_behind_mpc {
                    m = m.with_predictor_behind_mpc(name).map_err(setup)?;
                }
                Brain::Mpc(Box::new(m))
            }
            _ => Brain::Follower(
                (self.follower_factory)(vtype, control, road, params).map_err(RunError::Setup)?,
            ),
        })
    }

    /// Runs the scenario to its end.
    pub fn run(&self) -> Result<RunSummary, RunError> {
        // The whole run, SUMO included, stays on one worker of rayon's pool, so every parallel
        // section starts on this thread at once: from outside the pool, a thread hands the work
        // over and sleeps until the woken workers are done, which cost about 10 % of the
        // benchmark's wall time at two sections per step (scenarios/sumo/README.md).
        rayon::scope(|_| self.run_on_worker())
    }

    fn run_on_worker(&self) -> Result<RunSummary, RunError> {
        let mut run = Run::start(self)?;
        let end_s = self.config.end_time_s().unwrap_or(f64::INFINITY);
        // Simulated seconds; hidden off a terminal (and without an end to count to).
        let bar = if end_s.is_finite() {
            leadpredict::cmd::progress_bar("SUMO", end_s as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        while run.sumo.min_expected()? > 0 && run.t < end_s {
            run.step()?;
            bar.set_position(run.t as u64);
        }
        bar.finish_and_clear();
        run.finish()
    }

    /// SUMO's command line for this scenario.
    pub fn sumo_args(&self) -> Result<Vec<String>, RunError> {
        let cfg = &self.config;
        let sumocfg = cfg.sumocfg_path();
        if !sumocfg.is_file() {
            return Err(RunError::Setup(format!(
                "{}: sumocfg = {:?} does not exist ({})",
                cfg.source.display(),
                cfg.sumocfg,
                sumocfg.display()
            )));
        }
        let mut args = vec![
            "-c".to_string(),
            sumocfg.to_string_lossy().into_owned(),
            "--no-step-log".into(),
            "true".into(),
        ];
        args.extend(cfg.sumo_args.iter().cloned());
        args.extend(self.extra_sumo_args.iter().cloned());
        Ok(args)
    }
}

/// One run in progress.
struct Run<'a> {
    runner: &'a Runner,
    sumo: Sumo,
    /// Said once per run: a route whose lanes have no slope.
    warned_flat: bool,
    /// The controlled vTypes' `mass` in the route files.
    route_masses: BTreeMap<String, f64>,
    /// SUMO's step length [s].
    dt: f64,
    t: f64,
    steps: u64,
    wall: Instant,
    timing: Timing,
    sumo_start_cpu_s: f64,
    geometries: HashMap<Vec<String>, Arc<RouteGeometry>>,
    active: BTreeMap<String, Controlled>,
    done: Vec<TruckSummary>,
    collisions: Vec<CollisionRecord>,
    /// MPC followers started so far (for the round robin of solve phases).
    new_followers: usize,
    /// SUMO ids of the MPC followers on the road (a radar target among them is one).
    mpc_ids: HashSet<String>,
    solve_times_ms: Vec<f64>,
    solve_step_cpu_ms: Vec<f64>,
    /// Controller CPU (the trucks' steps, and the deferred solves of the trucks that left), and
    /// the part run while SUMO stepped [s].
    busy_s: f64,
    deferred_s: f64,
    trace: Option<csv::Writer<std::fs::File>>,
}

impl<'a> Run<'a> {
    /// Starts SUMO and checks the scenario against it.
    fn start(runner: &'a Runner) -> Result<Run<'a>, RunError> {
        let cfg = &runner.config;
        let args = runner.sumo_args()?;
        let wall = Instant::now();
        let timing = Timing {
            threads: rayon::current_num_threads(),
            ..Timing::default()
        };
        let cpu_at_start = thread_cpu_s();
        // Before SUMO starts: a disagreeing mass is the file's error, not SUMO's.
        let route_masses = cfg.route_masses()?;
        let sumo = Sumo::start(&args)?;
        let mut run = Run {
            runner,
            warned_flat: false,
            route_masses,
            dt: 0.0,
            t: 0.0,
            steps: 0,
            timing,
            sumo_start_cpu_s: thread_cpu_s() - cpu_at_start,
            geometries: HashMap::new(),
            active: BTreeMap::new(),
            done: Vec::new(),
            collisions: Vec::new(),
            new_followers: 0,
            mpc_ids: HashSet::new(),
            solve_times_ms: Vec::new(),
            solve_step_cpu_ms: Vec::new(),
            busy_s: 0.0,
            deferred_s: 0.0,
            trace: None,
            wall,
            sumo,
        };
        run.timing.sumo_start_s = wall.elapsed().as_secs_f64();
        let known = run.sumo.vehicle_type_ids()?;
        cfg.check_types(&known)?;
        for w in cfg
            .warnings()
            .iter()
            .chain(&cfg.unlisted_type_warnings(&known))
        {
            eprintln!("warning: {w}");
        }
        // Say who drives what: a vType missing from the TOML is otherwise silently SUMO's.
        let controlled: Vec<&str> = cfg.types.keys().map(String::as_str).collect();
        let by_sumo: Vec<&str> = known
            .iter()
            .map(String::as_str)
            .filter(|t| !controlled.contains(t) && !t.starts_with("DEFAULT_"))
            .collect();
        eprintln!(
            "controlled by leadpredict: {}; driven by SUMO: {}",
            controlled.join(", "),
            if by_sumo.is_empty() {
                "none".to_string()
            } else {
                by_sumo.join(", ")
            }
        );
        run.dt = run.sumo.delta_t()?;
        if run.dt >= 1.0 - PERIOD_SLACK_S {
            eprintln!(
                "warning: {}: SUMO step length {} s: the controllers see the traffic once a second \
                 and a leader behind a car alternates full throttle and braking (issue 16: +41 % \
                 fuel against 0.1 s steps); use <step-length value=\"0.1\"/>",
                cfg.sumocfg_path().display(),
                run.dt
            );
        }
        if cfg.control_period_s + PERIOD_SLACK_S < run.dt {
            // The controllers run once per SUMO step at most; a shorter period would be a lie.
            return Err(RunError::Setup(format!(
                "control_period_s = {} s is shorter than the SUMO step length ({} s) of {}",
                cfg.control_period_s,
                run.dt,
                cfg.sumocfg_path().display()
            )));
        }
        run.t = run.sumo.time()?;
        if let Some(p) = &runner.trace {
            run.trace = Some(csv::Writer::from_path(p).map_err(|e| RunError::Output {
                file: p.clone(),
                source: e.into(),
            })?);
        }
        Ok(run)
    }

    /// One SUMO step.
    fn step(&mut self) -> Result<(), RunError> {
        let io_started = self.step_sumo()?;
        let io_cpu = thread_cpu_s();
        self.take_arrivals()?;
        let colliding = self.sumo.colliding()?;
        if !colliding.is_empty() {
            self.collisions.push(CollisionRecord {
                t: self.t,
                vehicles: colliding,
            });
        }
        self.take_departures()?;
        let readings = self.read_trucks()?;

        // Controllers and truck models: independent per truck.
        let (period, dt) = (self.runner.config.control_period_s, self.dt);
        let controllers_started = Instant::now();
        self.timing.sumo_io_s += (controllers_started - io_started).as_secs_f64();
        self.timing.sumo_io_cpu_s += thread_cpu_s() - io_cpu;
        // The CPU of each worker's share, read once per share rather than once per truck.
        self.busy_s += self
            .active
            .par_iter_mut()
            .fold(thread_cpu_s, |start, (_, c)| {
                c.advance(period, dt);
                start
            })
            .map(|start| thread_cpu_s() - start)
            .sum::<f64>();
        let (push_started, push_cpu) = (Instant::now(), thread_cpu_s());
        self.timing.controllers_s += (push_started - controllers_started).as_secs_f64();
        self.timing.truck_steps += self.active.len() as u64;

        self.push_speeds(readings)?;
        self.timing.sumo_io_s += push_started.elapsed().as_secs_f64();
        self.timing.sumo_io_cpu_s += thread_cpu_s() - push_cpu;
        Ok(())
    }

    /// Steps SUMO while the other workers run the pending QP solves (they need no SUMO calls),
    /// then this one helps; returns when the step's reads and writes start.
    fn step_sumo(&mut self) -> Result<Instant, RunError> {
        let (step_started, step_cpu) = (Instant::now(), thread_cpu_s());
        let sumo = &mut self.sumo;
        let active = &mut self.active;
        let sumo_cpu_s = rayon::in_place_scope(|scope| {
            for c in active.values_mut().filter(|c| c.has_pending_solve()) {
                scope.spawn(move |_| c.solve_pending());
            }
            sumo.step().map(|()| thread_cpu_s() - step_cpu)
        })?;
        let io_started = Instant::now();
        self.timing.sumo_step_s += (io_started - step_started).as_secs_f64();
        self.timing.sumo_step_cpu_s += sumo_cpu_s;
        self.steps += 1;
        self.t = self.sumo.time()?;
        Ok(io_started)
    }

    /// Moves a truck that left the simulation to the results.
    fn retire(&mut self, id: &str, mut c: Controlled, arrived: bool) {
        self.mpc_ids.remove(id);
        self.busy_s += c.busy_s;
        self.deferred_s += c.deferred_s;
        self.done.push(c.summary(
            id,
            self.t,
            arrived,
            &mut self.solve_times_ms,
            &mut self.solve_step_cpu_ms,
        ));
    }

    fn take_arrivals(&mut self) -> Result<(), RunError> {
        for id in self.sumo.arrived()? {
            if let Some(c) = self.active.remove(&id) {
                self.retire(&id, c, true);
            }
        }
        Ok(())
    }

    /// Starts a model and controller for every departed vehicle of a controlled type.
    fn take_departures(&mut self) -> Result<(), RunError> {
        let cfg = &self.runner.config;
        for id in self.sumo.departed()? {
            let vtype = self.sumo.vehicle_type(&id)?;
            let Some(control) = cfg.types.get(&vtype) else {
                continue;
            };
            let route = self.sumo.route(&id)?;
            let geometry = match self.geometries.get(&route) {
                Some(g) => Arc::clone(g),
                None => {
                    let g = Arc::new(RouteGeometry::build(&self.sumo, &id, &route)?);
                    if !self.warned_flat && g.road().is_flat() {
                        self.warned_flat = true;
                        eprintln!(
                            "warning: {}: the lanes of {id}'s route have no elevation (flat z): \
                             the predictor and the MPC see no slope; build the network with \
                             heights (scenarios/sumo/build_networks.py)",
                            cfg.sumocfg_path().display()
                        );
                    }
                    self.geometries.insert(route, Arc::clone(&g));
                    g
                }
            };
            let road = geometry.road();
            let s = geometry.position(
                self.sumo.route_index(&id)?.max(0) as usize,
                &self.sumo.road_id(&id)?,
                self.sumo.lane_position(&id)?,
            );
            let params = cfg.truck_params(&vtype, &self.route_masses);
            let truck = Truck::new(params.clone(), s, self.sumo.speed(&id)?);
            let brain = self.runner.brain(&vtype, control, &road, &params)?;
            let safe_gap_m = match control {
                TypeControl::Mpc { mpc, .. } => Some(mpc.safe_gap_m()),
                _ => None,
            };
            let sensors = Sensors::new(cfg.sensor.clone(), seed_for(cfg.seed, &id));
            let mut controlled = Controlled::new(
                vtype,
                control.name(),
                truck,
                road,
                geometry,
                brain,
                sensors,
                safe_gap_m,
                self.t,
            );
            controlled.drafting = cfg.drafting.then(Drafting::default);
            if matches!(control, TypeControl::Mpc { .. }) {
                self.mpc_ids.insert(id.clone());
            }
            controlled.lanes = Some(crate::overtake::for_type(cfg, &controlled.vtype, control));
            if cfg.target_following {
                controlled.bound_by_target_leader();
            }
            self.active.insert(id, controlled);
        }
        Ok(())
    }

    /// Reads every controlled truck from SUMO (main thread: libsumo is not thread-safe).
    fn read_trucks(&mut self) -> Result<Vec<Reading>, RunError> {
        let cfg = &self.runner.config;
        let mut readings = Vec::with_capacity(self.active.len());
        for (id, c) in self.active.iter_mut() {
            readings.push(c.read(
                &mut self.sumo,
                id,
                (self.t, self.dt),
                cfg.radar_range_m,
                cfg.control_period_s,
                (
                    &mut self.new_followers,
                    (cfg.solve_phases, cfg.seed),
                    &self.mpc_ids,
                ),
            )?);
        }
        Ok(readings)
    }

    /// Writes the trace rows and asks SUMO for the model speeds.
    fn push_speeds(&mut self, readings: Vec<Reading>) -> Result<(), RunError> {
        for ((id, c), reading) in self.active.iter_mut().zip(readings) {
            if let (Some(w), Some(report)) = (self.trace.as_mut(), c.report.as_ref()) {
                let Reading {
                    v_sumo,
                    truth,
                    fuel_sumo_gps,
                } = reading;
                let view = c.mpc_view(self.t);
                let row = TraceRow {
                    t: self.t,
                    id,
                    s_m: c.truck.s,
                    v_mps: v_sumo,
                    v_asked_mps: c.asked_speed.unwrap_or(f64::NAN),
                    gear: report.gear,
                    grade: c.road.grade(c.truck.s),
                    leader: c.leader.as_deref().unwrap_or(""),
                    gap_m: truth.map(|(g, _)| g),
                    v_leader_mps: truth.map(|(_, rel)| rel + v_sumo),
                    engine_torque_nm: report.engine_torque_nm,
                    brake_force_n: report.retarder_force_n + report.service_brake_force_n,
                    fuel_model_gps: report.fuel_rate_gps,
                    fuel_sumo_gps,
                    pred_v5_mps: view.0,
                    pred_v30_mps: view.1,
                    v_ref_mps: view.2,
                    fallback: view.3,
                };
                w.serialize(row).map_err(|e| RunError::Output {
                    file: self.runner.trace.clone().unwrap_or_default(),
                    source: e.into(),
                })?;
            }
            self.sumo.set_speed(id, c.truck.v)?;
            c.asked_speed = Some(c.truck.v);
        }
        Ok(())
    }

    /// The trucks still running become results; SUMO closes; the timing is summed up.
    fn finish(mut self) -> Result<RunSummary, RunError> {
        for (id, c) in std::mem::take(&mut self.active) {
            self.retire(&id, c, false);
        }
        let (busy_s, deferred_s) = (self.busy_s, self.deferred_s);
        let timing = &mut self.timing;
        timing.controllers_cpu_s = busy_s;
        timing.overlapped_cpu_s = deferred_s;
        let threads = timing.threads.max(1) as f64;
        timing.uncontended_wall_s = self.sumo_start_cpu_s
            + timing
                .sumo_step_cpu_s
                .max((timing.sumo_step_cpu_s + deferred_s) / threads)
            + timing.sumo_io_cpu_s
            + (busy_s - deferred_s) / threads;
        timing.mpc_solves = self.solve_times_ms.len();
        timing.mpc_solve_ms_median = stats::quantile(&self.solve_times_ms, 0.5);
        timing.mpc_solve_ms_p99 = stats::quantile(&self.solve_times_ms, 0.99);
        timing.mpc_solve_step_cpu_ms_median = stats::quantile(&self.solve_step_cpu_ms, 0.5);
        timing.mpc_solve_step_cpu_ms_p99 = stats::quantile(&self.solve_step_cpu_ms, 0.99);
        self.done.sort_by(|a, b| a.id.cmp(&b.id));
        self.sumo.close()?;
        let wall_time_s = self.wall.elapsed().as_secs_f64();
        let t = self.t;
        Ok(RunSummary {
            scenario: self.runner.config.source.display().to_string(),
            sumocfg: self.runner.config.sumocfg_path().display().to_string(),
            backend: if crate::sumo::is_libsumo() {
                "libsumo"
            } else {
                "libtraci"
            },
            sim_time_s: t,
            steps: self.steps,
            wall_time_s,
            real_time_factor: if wall_time_s > 0.0 {
                t / wall_time_s
            } else {
                f64::INFINITY
            },
            controlled_trucks: self.done.len(),
            collisions: self.collisions,
            timing: self.timing,
            trucks: self.done,
        })
    }
}
