//! One truck that leadpredict drives inside SUMO: its model, its controller (behind the core's
//! safety layer), its sensors, and what it has done. The SUMO side reads it on the main thread
//! ([`Controlled::read`]); the controller and model then run without SUMO calls
//! ([`Controlled::advance`]), so trucks run in parallel.

use std::collections::HashSet;
use std::sync::Arc;

use leadpredict::follow::{FollowerController, FollowerInput, RetargetingMpc, SafetyLayer};
use leadpredict::predict::following::{self, AheadOfTarget, FollowingSignal};
use leadpredict::road::Road;
use leadpredict::sensor::{GpsReading, RadarReading, Sensors};
use leadpredict::units;
use leadpredict::vehicle::{Command, Drafting, StepReport, Truck};

use crate::overtake::LaneChanges;
use crate::route::RouteGeometry;
use crate::solve_phase::SolvePhases;
use crate::summary::{thread_cpu_s, GapStats, Sighting, TruckSummary};
use crate::sumo::{Sumo, SumoError};

/// Shorter trips get no fuel per 100 km (NaN, null in JSON) [m].
pub const MIN_FUEL_DISTANCE_M: f64 = 1000.0;

/// Speed difference between what we asked SUMO and what it drove that counts as an override
/// [m/s]: SUMO rounds speeds to well below this; an intervention of its safe-speed check is larger.
const OVERRIDE_TOL_MPS: f64 = 0.05;

/// Slack on "the next control time is due" [s]: control times are sums of float periods.
const CONTROL_TIME_SLACK_S: f64 = 1e-9;

/// The controller of one truck.
pub enum Brain {
    /// A target truck's CC / LACC with its ACC, an `acc` follower, or a factory's follower.
    Follower(Box<dyn FollowerController>),
    /// The predictor + MPC follower, retargeted by [`Controlled::read`].
    Mpc(Box<RetargetingMpc>),
}

impl FollowerController for Brain {
    fn name(&self) -> &'static str {
        match self {
            Brain::Follower(f) => f.name(),
            Brain::Mpc(m) => m.name(),
        }
    }

    fn command(&mut self, input: &FollowerInput, truck: &Truck, road: &Road, dt: f64) -> Command {
        match self {
            Brain::Follower(f) => f.command(input, truck, road, dt),
            Brain::Mpc(m) => m.command(input, truck, road, dt),
        }
    }
}

/// What one truck saw in SUMO this step (for the trace).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reading {
    /// The speed SUMO drove [m/s].
    pub v_sumo: f64,
    /// Gap [m] and relative speed [m/s] to the vehicle ahead in radar range.
    pub truth: Option<(f64, f64)>,
    pub fuel_sumo_gps: f64,
}

/// What the controller of one truck sees this step.
#[derive(Debug, Clone, Copy)]
struct StepInput {
    t: f64,
    radar: RadarReading,
    gps: GpsReading,
}

/// How far behind a truck SUMO is asked for a follower whose wake effect counts [m].
const FOLLOWER_RANGE_M: f64 = 100.0;

/// How far ahead of the radar target its own leader is looked for [m]: what a radar may see past
/// a car at short range (`predict::following`); beyond the 3 s time gap at 80 km/h (67 m).
const AHEAD_OF_TARGET_RANGE_M: f64 = 100.0;

pub(crate) struct Controlled {
    pub vtype: String,
    pub control_name: &'static str,
    pub truck: Truck,
    pub road: Arc<Road>,
    pub geometry: Arc<RouteGeometry>,
    brain: SafetyLayer<Brain>,
    sensors: Sensors,
    cmd: Command,
    next_control_t: f64,
    depart_s: f64,
    start_s: f64,
    /// The speed last pushed to SUMO [m/s].
    pub asked_speed: Option<f64>,
    /// SUMO id of the radar target.
    pub leader: Option<String>,
    gaps: GapStats,
    /// This step's inputs (read from SUMO on the main thread) and outputs.
    step_input: Option<StepInput>,
    pub report: Option<StepReport>,
    fuel_sumo_g: f64,
    overrides: u32,
    /// CPU time spent in this truck's deferred QP solves [s] (the runner counts the CPU of
    /// [`Controlled::advance`] per parallel section, not per truck: a thread-CPU clock read is a
    /// system call, about 1-2 us here, against a truck step of tens of us).
    pub busy_s: f64,
    /// The part of `busy_s` run while SUMO stepped [s].
    pub deferred_s: f64,
    /// CPU time of every control step that solved the QP (predictor, QP, command) [ms].
    solve_step_cpu_ms: Vec<f64>,
    /// CPU time of the pending QP solve run since the last command [s].
    pending_cpu_s: f64,
    /// Gap-dependent drag of this truck (None: constant drag).
    pub drafting: Option<Drafting>,
    /// Radar targets seen so far (the random solve phase is drawn per target).
    targets: u32,
    /// Lane policy and lane changes (None: SUMO's lanes untouched and not counted).
    pub lanes: Option<LaneChanges>,
    /// An MPC follower's view of the vehicle ahead of its target (see
    /// [`Controlled::bound_by_target_leader`]), and the time that target followed it [s].
    following: Option<FollowingSignal>,
    target_following_s: f64,
}

impl Controlled {
    /// A truck departing at `t` at route position `s` [m] and speed `v` [m/s].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        vtype: String,
        control_name: &'static str,
        truck: Truck,
        road: Arc<Road>,
        geometry: Arc<RouteGeometry>,
        brain: Brain,
        sensors: Sensors,
        safe_gap_m: Option<f64>,
        t: f64,
    ) -> Controlled {
        Controlled {
            vtype,
            control_name,
            start_s: truck.s,
            truck,
            road,
            geometry,
            brain: SafetyLayer::new(brain),
            sensors,
            cmd: Command::coast(),
            next_control_t: t,
            depart_s: t,
            asked_speed: None,
            leader: None,
            gaps: GapStats::new(safe_gap_m),
            step_input: None,
            report: None,
            fuel_sumo_g: 0.0,
            overrides: 0,
            busy_s: 0.0,
            deferred_s: 0.0,
            solve_step_cpu_ms: Vec::new(),
            pending_cpu_s: 0.0,
            drafting: None,
            targets: 0,
            lanes: None,
            following: None,
            target_following_s: 0.0,
        }
    }

    /// An MPC follower's predictions are bounded by the vehicle ahead of its radar target while
    /// the target follows it (`predict::following`); SUMO's leader of the target stands in for
    /// what the radar sees past it.
    pub fn bound_by_target_leader(&mut self) {
        if let Brain::Mpc(m) = &mut self.brain.inner {
            let signal = FollowingSignal::default();
            m.set_following_signal(signal.clone());
            self.following = Some(signal);
        }
    }

    fn mpc(&self) -> Option<&RetargetingMpc> {
        match &self.brain.inner {
            Brain::Mpc(m) => Some(m),
            Brain::Follower(_) => None,
        }
    }

    /// Reads the truck `id` from SUMO at time `t` (main thread: libsumo is not thread-safe): its
    /// speed (counting SUMO's overrides of the one we asked), position, fuel and radar target.
    /// A new target restarts an MPC follower on the solve phase the schedule gives it
    /// (`new_followers` counts the followers started so far; with the schedule, the run's seed),
    /// told whether the target is one of the MPC followers `mpc_ids`.
    pub fn read(
        &mut self,
        sumo: &mut Sumo,
        id: &str,
        (t, dt): (f64, f64),
        radar_range_m: f64,
        control_period_s: f64,
        (new_followers, phases, mpc_ids): (&mut usize, (SolvePhases, u64), &HashSet<String>),
    ) -> Result<Reading, SumoError> {
        let state = sumo.state(id)?;
        let v_sumo = state.speed_mps;
        if self
            .asked_speed
            .is_some_and(|asked| v_sumo < asked - OVERRIDE_TOL_MPS)
        {
            self.overrides += 1;
        }
        self.truck.v = v_sumo;
        self.truck.s = self.geometry.position_on(
            state.route_index.max(0) as usize,
            state.on_junction,
            state.lane_position_m,
        );
        let fuel_sumo_gps = state.fuel_mg_per_s / 1000.0;
        self.fuel_sumo_g += fuel_sumo_gps * dt;

        // Only a leader within radar range is a target (see `Sumo::leader`).
        let leader = sumo.leader(id, radar_range_m)?;
        let truth = leader.as_ref().map(|l| (l.gap_m, l.speed_mps - v_sumo));
        // Drafting from the true gaps to the vehicles ahead (truck or car alike) and behind.
        if let Some(d) = self.drafting {
            let behind = sumo.follower_gap(id, FOLLOWER_RANGE_M)?;
            self.truck
                .set_gaps(Some(&d), leader.as_ref().map(|l| l.gap_m), behind);
        }
        let leader_id = leader.as_ref().map(|l| l.id.clone());
        let new_target = leader_id != self.leader;
        if let Some(lanes) = &mut self.lanes {
            lanes.step(
                sumo,
                id,
                (state.on_junction, self.truck.s, v_sumo),
                (leader.as_ref(), new_target),
                &self.geometry,
                radar_range_m,
                dt,
            )?;
        }
        let sighting = leader
            .as_ref()
            .zip(truth)
            .map(|(l, (gap_m, rel))| Sighting {
                id: &l.id,
                gap_m,
                relative_speed_mps: rel,
            });
        self.gaps.record(t, dt, v_sumo, sighting, new_target);
        if new_target {
            if let Brain::Mpc(m) = &mut self.brain.inner {
                let length = match &leader {
                    Some(l) => Some(sumo.length(&l.id)?),
                    None => None,
                };
                // Spread over the solve phases (round robin by default): the QP load is the same
                // at every control step whatever the departure times (trucks departing on whole
                // seconds would all solve on one step in two at 0.5 s steps, and SUMO would step
                // the other one with a core idle).
                let (schedule, seed) = phases;
                let phase_s = schedule.phase_s(
                    (*new_followers, seed, id, self.targets),
                    m.solve_phases(control_period_s),
                    control_period_s,
                );
                *new_followers += usize::from(length.is_some());
                self.targets += 1;
                let behind_mpc = leader.as_ref().is_some_and(|l| mpc_ids.contains(&l.id));
                m.retarget_behind(length, phase_s, behind_mpc);
                self.pending_cpu_s = 0.0;
            }
            self.leader = leader_id;
        }
        if let Some(signal) = &self.following {
            let ahead = match &leader {
                Some(l) => sumo
                    .leader(&l.id, AHEAD_OF_TARGET_RANGE_M)?
                    .map(|a| AheadOfTarget {
                        t,
                        gap_m: a.gap_m,
                        speed_mps: a.speed_mps,
                    }),
                None => None,
            };
            if let (Some(a), Some(l)) = (&ahead, &leader) {
                if following::is_following(a.gap_m, l.speed_mps) {
                    self.target_following_s += dt;
                }
            }
            signal.set(ahead);
        }
        let radar = self.sensors.radar(t, dt, truth);
        let gps = self.sensors.gps(self.truck.s, self.truck.v);
        self.step_input = Some(StepInput { t, radar, gps });
        Ok(Reading {
            v_sumo,
            truth,
            fuel_sumo_gps,
        })
    }

    /// Controller (when due) and truck model over one SUMO step: no SUMO calls, so trucks run in
    /// parallel.
    pub fn advance(&mut self, control_period_s: f64, dt: f64) {
        let Some(StepInput { t, radar, gps }) = self.step_input.take() else {
            return;
        };
        if t + CONTROL_TIME_SLACK_S >= self.next_control_t {
            self.next_control_t += control_period_s;
            let input = FollowerInput { t, gps, radar };
            let solves_before = self.mpc().map(RetargetingMpc::solves);
            // Only an MPC follower's control step may solve; only its CPU is asked for.
            let cpu_before = solves_before.map_or(0.0, |_| thread_cpu_s());
            self.cmd = self
                .brain
                .command(&input, &self.truck, &self.road, control_period_s);
            if let (Some(before), Some(m)) = (solves_before, self.mpc()) {
                if m.solves() > before {
                    let cpu = thread_cpu_s() - cpu_before + self.pending_cpu_s;
                    self.solve_step_cpu_ms.push(1e3 * cpu);
                    self.pending_cpu_s = 0.0;
                }
            }
        }
        self.report = Some(self.truck.step(&self.road, &self.cmd, dt));
    }

    /// An MPC follower's view at `t` for the trace: the leader speed its last prediction gives
    /// at `t + 5 s` and `t + 30 s`, the plan's reference speed now, and whether the safety law
    /// drives (NaN and false without an MPC follower).
    pub fn mpc_view(&self, t: f64) -> (f64, f64, f64, bool) {
        let Some(f) = self.mpc().and_then(RetargetingMpc::follower) else {
            return (f64::NAN, f64::NAN, f64::NAN, false);
        };
        let at = |ahead: f64| {
            let p = f.leader_prediction();
            if p.is_empty() {
                f64::NAN
            } else {
                p.speed_at(t + ahead)
            }
        };
        (
            at(5.0),
            at(30.0),
            f.reference_speed(t).unwrap_or(f64::NAN),
            f.status().fallback.is_some(),
        )
    }

    pub fn has_pending_solve(&self) -> bool {
        self.mpc().is_some_and(RetargetingMpc::has_pending_solve)
    }

    /// Runs the controller's deferred work (an MPC follower's pending QP solve): no SUMO calls,
    /// so it runs while SUMO steps.
    pub fn solve_pending(&mut self) {
        if let Brain::Mpc(m) = &mut self.brain.inner {
            let started = thread_cpu_s();
            m.solve_pending();
            let cpu = thread_cpu_s() - started;
            self.busy_s += cpu;
            self.deferred_s += cpu;
            self.pending_cpu_s += cpu;
        }
    }

    /// The truck's results at `end_s`; its QP solve times and solve-step CPU times are appended
    /// to `solve_times_ms` and `solve_step_cpu_ms`.
    pub fn summary(
        &mut self,
        id: &str,
        end_s: f64,
        arrived: bool,
        solve_times_ms: &mut Vec<f64>,
        solve_step_cpu_ms: &mut Vec<f64>,
    ) -> TruckSummary {
        let distance = self.truck.s - self.start_s;
        // Over a few hundred metres the start and the stop dominate: no per-100 km figure.
        let per_100km = |g: f64| {
            if distance >= MIN_FUEL_DISTANCE_M {
                units::litres_per_100km(g / 1000.0, distance)
            } else {
                f64::NAN
            }
        };
        let duration = end_s - self.depart_s;
        let mut s = TruckSummary {
            id: id.to_string(),
            vtype: self.vtype.clone(),
            controller: self.control_name.to_string(),
            depart_s: self.depart_s,
            end_s,
            arrived,
            distance_m: distance,
            mean_speed_kmh: if duration > 0.0 {
                distance / duration * units::KMH_PER_MPS
            } else {
                0.0
            },
            fuel_model_g: self.truck.fuel_g,
            fuel_model_l_per_100km: per_100km(self.truck.fuel_g),
            fuel_sumo_g: self.fuel_sumo_g,
            fuel_sumo_l_per_100km: per_100km(self.fuel_sumo_g),
            brake_energy_kj: self.truck.brake_energy_j / 1e3,
            engine_work_mj: self.truck.engine_work_j / 1e6,
            sumo_speed_overrides: self.overrides,
            safety_interventions: self.brain.interventions(),
            ..TruckSummary::default()
        };
        self.gaps.fill(&mut s);
        if let Some(lanes) = &self.lanes {
            s.lane_changes = lanes.lane_changes;
            s.behind_slower_s = lanes.behind_slower_s;
        }
        s.target_following_s = self.following.as_ref().map(|_| self.target_following_s);
        if let Brain::Mpc(m) = &mut self.brain.inner {
            m.retire_follower();
            let times = m.solve_times_ms();
            let n = times.len();
            solve_times_ms.extend_from_slice(times);
            solve_step_cpu_ms.extend_from_slice(&self.solve_step_cpu_ms);
            s.mpc_solves = n;
            s.mpc_solve_ms_mean = (n > 0).then(|| times.iter().sum::<f64>() / n as f64);
            s.mpc_solve_ms_max = (n > 0).then(|| times.iter().copied().fold(0.0, f64::max));
            s.mpc_fallback_steps = m.fallback_steps();
            s.mpc_stale_plans = m.stale_plans();
            s.predictor_trained_s = Some(m.trained_s());
        }
        s
    }
}
