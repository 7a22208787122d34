//! What a run reports: per-truck results ([`TruckSummary`], with the gap and cut-in statistics of
//! [`GapStats`]), the run's [`Timing`], and their files (`summary.json`, `trucks.csv`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::runner::RunError;

/// Own speed [m/s] above which the time gap (gap / speed) counts: below it a short gap in a queue
/// is no risk, and the ratio blows up towards a standstill.
const TIME_GAP_MIN_SPEED_MPS: f64 = 5.0;

/// Per-truck results.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TruckSummary {
    pub id: String,
    pub vtype: String,
    pub controller: String,
    pub depart_s: f64,
    pub end_s: f64,
    pub arrived: bool,
    pub distance_m: f64,
    pub mean_speed_kmh: f64,
    /// Fuel from leadpredict's fuel map [g] and per 100 km [l].
    pub fuel_model_g: f64,
    pub fuel_model_l_per_100km: f64,
    /// SUMO's HBEFA4 fuel [g] (cross-check only: the model's documented fit error is about 29 %).
    pub fuel_sumo_g: f64,
    pub fuel_sumo_l_per_100km: f64,
    pub brake_energy_kj: f64,
    pub engine_work_mj: f64,
    /// Bumper-to-bumper gap to whatever was ahead within radar range (None: never anything).
    pub min_gap_m: Option<f64>,
    pub mean_gap_m: Option<f64>,
    /// Smallest gap / own speed while above 5 m/s [s].
    pub min_time_gap_s: Option<f64>,
    pub leader_changes: u32,
    /// The vehicle seen ahead in radar range the longest: a platoon member's own leader (the
    /// string-stability rule of `brake_rule` compares against it).
    pub main_leader: Option<String>,
    /// Safe distance of an MPC follower [m] (`min_gap_fraction` x `desired_gap_m`).
    pub safe_gap_m: Option<f64>,
    /// Radar target changes that put a vehicle ahead closer than the safe distance.
    pub cut_ins: Vec<CutIn>,
    /// Smallest gap outside cut-in recoveries (from a cut-in until the gap is back above the safe
    /// distance) [m].
    pub min_gap_outside_cut_ins_m: Option<f64>,
    /// Largest closing speed at which the gap crossed below the safe distance outside cut-ins
    /// [m/s] (what the emergency law has to remove).
    pub max_closing_below_safe_mps: Option<f64>,
    /// Time spent closer than the safe distance outside cut-in recoveries [s].
    pub time_below_safe_s: f64,
    /// MPC: QP solves, their mean and largest wall time [ms], control steps on the safety law.
    pub mpc_solves: usize,
    pub mpc_solve_ms_mean: Option<f64>,
    pub mpc_solve_ms_max: Option<f64>,
    pub mpc_fallback_steps: u32,
    /// Plans built with a latency (`mpc.solve_latency_s`) that the radar contradicted at their
    /// start, so the QP was solved again at once.
    pub mpc_stale_plans: u32,
    /// Time the leader predictor had learned enough to be trusted [s].
    pub predictor_trained_s: Option<f64>,
    /// Steps in which SUMO's safe-speed check drove slower than the model asked.
    pub sumo_speed_overrides: u32,
    /// Steps in which the plugin's safety layer overrode the controller.
    pub safety_interventions: u32,
    /// Lane changes, and time close behind traffic slower than the set speed [s]
    /// (crate::overtake).
    pub lane_changes: u32,
    pub behind_slower_s: f64,
    /// MPC followers with `target_following`: time their radar target followed a vehicle
    /// within 3 s (leadpredict::predict::following) [s].
    pub target_following_s: Option<f64>,
}

/// A vehicle that became the radar target closer than the safe distance.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CutIn {
    pub t: f64,
    pub leader: String,
    pub gap_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CollisionRecord {
    pub t: f64,
    pub vehicles: Vec<String>,
}

/// Results of one run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub sumocfg: String,
    pub backend: &'static str,
    pub sim_time_s: f64,
    pub steps: u64,
    pub wall_time_s: f64,
    pub real_time_factor: f64,
    pub controlled_trucks: usize,
    pub collisions: Vec<CollisionRecord>,
    pub timing: Timing,
    pub trucks: Vec<TruckSummary>,
}

/// Where the time of a run went [s], and the MPC solve times. `*_cpu_s` are thread CPU times:
/// on a machine shared with other work, wall times include waiting for a core.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    /// Loading the network and routes (`Simulation.load`).
    pub sumo_start_s: f64,
    /// SUMO's own simulation steps (its car-following, lane changes, insertion, collisions); wall
    /// time includes waiting for the QP solves that run alongside (`overlapped_cpu_s`).
    pub sumo_step_s: f64,
    pub sumo_step_cpu_s: f64,
    /// Reading the controlled trucks from SUMO, pushing their speeds, departures and arrivals.
    pub sumo_io_s: f64,
    pub sumo_io_cpu_s: f64,
    /// Controllers and truck models: wall time of the parallel section.
    pub controllers_s: f64,
    /// CPU time of the controllers and truck models summed over trucks.
    pub controllers_cpu_s: f64,
    /// The part of `controllers_cpu_s` that ran while SUMO stepped: QP solves with a latency
    /// (`mpc.solve_latency_s`).
    pub overlapped_cpu_s: f64,
    /// The run's wall time on `threads` cores of its own with perfect balance (a lower bound):
    /// start, then SUMO's steps alongside the overlapped solves, then SUMO's reads and writes,
    /// then the rest of the controllers shared over the threads.
    pub uncontended_wall_s: f64,
    /// Worker threads of the parallel section.
    pub threads: usize,
    /// Controlled-truck steps (one truck, one SUMO step).
    pub truck_steps: u64,
    /// QP solves of all MPC followers and the median / 99th percentile of their wall time [ms].
    pub mpc_solves: usize,
    pub mpc_solve_ms_median: Option<f64>,
    pub mpc_solve_ms_p99: Option<f64>,
    /// CPU time of an MPC control step with a QP solve (predictor, QP, command) [ms].
    pub mpc_solve_step_cpu_ms_median: Option<f64>,
    pub mpc_solve_step_cpu_ms_p99: Option<f64>,
}

/// CPU time of the calling thread [s].
pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out pointer; CLOCK_THREAD_CPUTIME_ID exists on Linux.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if status != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

/// A vehicle ahead in radar range, as SUMO reports it.
#[derive(Debug, Clone, Copy)]
pub struct Sighting<'a> {
    pub id: &'a str,
    /// Bumper-to-bumper gap [m].
    pub gap_m: f64,
    /// Leader speed minus own speed [m/s].
    pub relative_speed_mps: f64,
}

/// Gap statistics of one truck: the smallest and mean gap, and the cut-ins (radar targets that
/// appear closer than an MPC follower's safe distance) with the time spent below that distance
/// outside the recoveries from them.
#[derive(Debug, Clone)]
pub struct GapStats {
    /// Safe distance of an MPC follower [m] (None: no cut-in accounting).
    safe_gap_m: Option<f64>,
    leader_changes: u32,
    cut_ins: Vec<CutIn>,
    /// From a cut-in until the gap is back above the safe distance.
    in_cut_in: bool,
    gap_min_outside_cut_ins: f64,
    closing_below_safe_max: f64,
    time_below_safe: f64,
    prev_gap: Option<f64>,
    gap_min: f64,
    gap_time_sum: f64,
    gap_time: f64,
    time_gap_min: f64,
    /// Time in radar range per vehicle ahead [s].
    time_behind: BTreeMap<String, f64>,
}

impl GapStats {
    pub fn new(safe_gap_m: Option<f64>) -> GapStats {
        GapStats {
            safe_gap_m,
            leader_changes: 0,
            cut_ins: Vec::new(),
            in_cut_in: false,
            gap_min_outside_cut_ins: f64::INFINITY,
            closing_below_safe_max: f64::NEG_INFINITY,
            time_below_safe: 0.0,
            prev_gap: None,
            gap_min: f64::INFINITY,
            gap_time_sum: 0.0,
            gap_time: 0.0,
            time_behind: BTreeMap::new(),
            time_gap_min: f64::INFINITY,
        }
    }

    /// One SUMO step of `dt` [s] at time `t` and own speed `v_mps`: `leader` is what is ahead in
    /// radar range, `new_target` whether it differs from the last step's.
    pub fn record(
        &mut self,
        t: f64,
        dt: f64,
        v_mps: f64,
        leader: Option<Sighting>,
        new_target: bool,
    ) {
        let safe_gap_m = self.safe_gap_m;
        let below_safe = |gap: f64| safe_gap_m.is_some_and(|safe| gap < safe);
        if new_target {
            if let Some(l) = &leader {
                self.leader_changes += 1;
                self.in_cut_in = below_safe(l.gap_m);
                if self.in_cut_in {
                    self.cut_ins.push(CutIn {
                        t,
                        leader: l.id.to_string(),
                        gap_m: l.gap_m,
                    });
                }
            }
        }
        if let Some(l) = &leader {
            match self.time_behind.get_mut(l.id) {
                Some(time) => *time += dt,
                None => {
                    self.time_behind.insert(l.id.to_string(), dt);
                }
            }
            self.gap_min = self.gap_min.min(l.gap_m);
            self.gap_time_sum += l.gap_m * dt;
            self.gap_time += dt;
            if v_mps > TIME_GAP_MIN_SPEED_MPS {
                self.time_gap_min = self.time_gap_min.min(l.gap_m / v_mps);
            }
            if self.in_cut_in && !below_safe(l.gap_m) {
                self.in_cut_in = false;
            }
            if !self.in_cut_in {
                self.gap_min_outside_cut_ins = self.gap_min_outside_cut_ins.min(l.gap_m);
                if let Some(safe) = self.safe_gap_m.filter(|&safe| l.gap_m < safe) {
                    self.time_below_safe += dt;
                    if self.prev_gap.is_some_and(|g| g >= safe) {
                        self.closing_below_safe_max =
                            self.closing_below_safe_max.max(-l.relative_speed_mps);
                    }
                }
            }
        }
        self.prev_gap = leader.map(|l| l.gap_m);
    }

    /// Fills the gap fields of `summary`.
    pub fn fill(&self, summary: &mut TruckSummary) {
        let finite = |x: f64| x.is_finite().then_some(x);
        summary.min_gap_m = finite(self.gap_min);
        summary.mean_gap_m = (self.gap_time > 0.0).then(|| self.gap_time_sum / self.gap_time);
        summary.min_time_gap_s = finite(self.time_gap_min);
        summary.leader_changes = self.leader_changes;
        // The longest; a tie goes to the first id.
        summary.main_leader = self
            .time_behind
            .iter()
            .fold(None::<(&String, f64)>, |best, (id, &time)| match best {
                Some((_, t)) if t >= time => best,
                _ => Some((id, time)),
            })
            .map(|(id, _)| id.clone());
        summary.safe_gap_m = self.safe_gap_m;
        summary.cut_ins = self.cut_ins.clone();
        summary.min_gap_outside_cut_ins_m = finite(self.gap_min_outside_cut_ins);
        summary.max_closing_below_safe_mps = finite(self.closing_below_safe_max);
        summary.time_below_safe_s = self.time_below_safe;
    }
}

/// Writes `summary.json` and `trucks.csv` into `dir`.
pub fn write_outputs(summary: &RunSummary, dir: &Path) -> Result<(), RunError> {
    let io = |file: PathBuf| move |source: std::io::Error| RunError::Output { file, source };
    std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
    let json_path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(summary).expect("summary serialises");
    std::fs::write(&json_path, json + "\n").map_err(io(json_path.clone()))?;
    let csv_path = dir.join("trucks.csv");
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| RunError::Output {
        file: csv_path.clone(),
        source: e.into(),
    })?;
    // One column per summary field; the cut-in list becomes `t:leader:gap` entries.
    let csv_error = |e: csv::Error| RunError::Output {
        file: csv_path.clone(),
        source: e.into(),
    };
    for (i, truck) in summary.trucks.iter().enumerate() {
        let serde_json::Value::Object(fields) =
            serde_json::to_value(truck).expect("summary serialises")
        else {
            unreachable!("a struct serialises to an object")
        };
        if i == 0 {
            w.write_record(fields.keys()).map_err(csv_error)?;
        }
        let cells = fields.iter().map(|(key, value)| match value {
            serde_json::Value::Null => String::new(),
            serde_json::Value::String(s) => s.clone(),
            serde_json::Value::Array(_) if key == "cut_ins" => truck
                .cut_ins
                .iter()
                .map(|c| format!("{:.1}:{}:{:.1}", c.t, c.leader, c.gap_m))
                .collect::<Vec<_>>()
                .join(" "),
            other => other.to_string(),
        });
        w.write_record(cells).map_err(csv_error)?;
    }
    w.flush().map_err(io(csv_path))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ahead(gap_m: f64, relative_speed_mps: f64) -> Option<Sighting<'static>> {
        Some(Sighting {
            id: "car",
            gap_m,
            relative_speed_mps,
        })
    }

    #[test]
    fn a_cut_in_is_excused_until_the_gap_recovers_and_a_later_dip_is_counted() {
        // Safe distance 12 m, 1 s steps at 20 m/s.
        let mut g = GapStats::new(Some(12.0));
        g.record(0.0, 1.0, 20.0, ahead(8.0, -1.0), true); // cut in at 8 m
        g.record(1.0, 1.0, 20.0, ahead(10.0, 2.0), false); // recovering
        g.record(2.0, 1.0, 20.0, ahead(13.0, 1.0), false); // recovered
        g.record(3.0, 1.0, 20.0, ahead(11.0, -3.0), false); // the follower's own dip
        let mut s = TruckSummary::default();
        g.fill(&mut s);
        assert_eq!(s.cut_ins.len(), 1);
        assert_eq!((s.cut_ins[0].t, s.cut_ins[0].gap_m), (0.0, 8.0));
        assert_eq!(s.leader_changes, 1);
        assert_eq!(s.min_gap_m, Some(8.0));
        assert_eq!(s.min_gap_outside_cut_ins_m, Some(11.0));
        assert_eq!(s.time_below_safe_s, 1.0);
        assert_eq!(s.max_closing_below_safe_mps, Some(3.0));
        assert_eq!(s.mean_gap_m, Some((8.0 + 10.0 + 13.0 + 11.0) / 4.0));
        assert_eq!(s.min_time_gap_s, Some(8.0 / 20.0));
        assert_eq!(s.main_leader.as_deref(), Some("car"));
    }

    #[test]
    fn the_main_leader_is_the_vehicle_followed_longest() {
        let mut g = GapStats::new(Some(12.0));
        let seen = |id| {
            Some(Sighting {
                id,
                gap_m: 30.0,
                relative_speed_mps: 0.0,
            })
        };
        // 3 s behind the platoon's truck, 2 s behind a car that cut in, then the truck again.
        for k in 0..7 {
            let id = if (3..5).contains(&k) { "car" } else { "p1_0" };
            g.record(k as f64, 1.0, 20.0, seen(id), k == 0 || k == 3 || k == 5);
        }
        let mut s = TruckSummary::default();
        g.fill(&mut s);
        assert_eq!(s.main_leader.as_deref(), Some("p1_0"));
        assert_eq!(s.leader_changes, 3);
        let mut none = TruckSummary::default();
        GapStats::new(None).fill(&mut none);
        assert_eq!(none.main_leader, None);
    }

    #[test]
    fn without_anything_ahead_there_are_no_gap_figures() {
        let mut g = GapStats::new(None);
        g.record(0.0, 1.0, 20.0, None, false);
        let mut s = TruckSummary::default();
        g.fill(&mut s);
        assert_eq!(
            (s.min_gap_m, s.mean_gap_m, s.min_time_gap_s),
            (None, None, None)
        );
        assert_eq!(s.max_closing_below_safe_mps, None);
    }
}
