//! `learned`: a predictor that assumes no particular controller. It learns, online, a map from
//! what the radar and the road map show — the speed relative to an estimated set speed, the
//! grade under the truck and the mean grades ahead of it at its own predicted positions — to the
//! speed change over the next second, by ridge regression on piecewise-linear features, and
//! free-runs that map along the road.
//!
//! Why these features: whatever keeps the speed (PI, switching CC, a human), it pulls towards a
//! set speed (the `dv` terms), loses speed on climbs it cannot hold, the more the steeper (the
//! grade hinges at 0.5/1.5/3 %), holds a cap downhill (the `dv > 0` terms and the speed range
//! clamp), and a look-ahead controller reacts to the grades ahead (the two preview means, and
//! their climbing parts: an eco-driving leader gathers speed before a climb but does not brake
//! before a descent the same way). Ridge shrinks the coefficients towards a physics prior
//! ([`prior`]), so that a map fitted on three minutes of road already pulls to the set speed and
//! coasts down steep descents, and every other unexcited feature stays at constant speed. The
//! set speed is the kernel mode of the speeds observed on level road (trucks spend most time at
//! it there; on a long climb a heavy truck crawls at its power limit, a sharper peak than its
//! cruise speed).
//!
//! The map is one law for the whole road, fitted on the hills seen so far; a leader may hold
//! more (or less) speed up this climb than that law says (its power at this speed, a gear it
//! keeps). So the free run adds the map's mean error over the newest half minute, measured and
//! applied only on the stretch of one grade where it was seen (offset-free prediction, as a
//! disturbance observer gives an MPC). And it starts from the newest samples' local line, not
//! their mean, which lags an accelerating leader. On the zoo's tune logs behind `auto`
//! (`ZOO_SPLIT=tune ZOO_ROADS='long_haul|hilly' scripts/zoo-compare.sh`) the mean saving against
//! constant speed went 0.505 % -> 0.522 % (the local error; 20 or 60 rows or a 1 % band gave
//! 0.519-0.523 %, a 0.1 m/s^2 cap 0.509 %) -> 0.571 % (the line's start; over 8 samples
//! 0.554 %).

mod prior;

use std::collections::VecDeque;

use nalgebra::{SMatrix, SVector};

use super::arx::integrate;
use super::{ConstantSpeed, Estimates, Horizon, Observation, Predictor, RoadMap, Trajectory};
use crate::road::Road;
use crate::sysid::stats;

/// Number of regression features.
const FEATURES: usize = 17;
/// Indices of the features the physics prior speaks about.
const F_DV: usize = 1;
const F_CLIMB_ABOVE_3: usize = 6;
const F_DESCENT_BELOW_1_5: usize = 8;
const F_CLIMB_ABOVE_SET: usize = 16;
type Vector = SVector<f64, FEATURES>;
type Matrix = SMatrix<f64, FEATURES, FEATURES>;

/// Half-width of the centred moving average the speed is smoothed with before differencing
/// [samples]: radar noise of 0.125 m/s on a 1 s difference is 0.18 m/s^2, larger than the
/// accelerations to learn; over 7 samples it is 0.025 m/s^2.
const SMOOTH_HALF: usize = 3;
/// Rows (seconds) kept: an hour, long enough to hold many hills, short enough to follow a
/// leader that changes its set speed.
const ROWS_KEPT: usize = 3600;
/// Rows needed before the map is fitted, and before it is trusted: with the prior a fit on two
/// minutes is sane, and trusted after three the tuning logs split at 300 s scored 60-150 s RMSE
/// 72 % (leader set) / 61 % (zoo) below constant speed in the median, against 67 % / 66 % split
/// at 1200 s (`study generalization --part tune --train-until 300`).
const ROWS_TO_FIT: usize = 120;
const ROWS_TO_TRUST: usize = 180;
/// Refit period [rows].
const REFIT_EVERY: usize = 60;
/// Ridge weight relative to the number of rows (features are scaled to order 1), towards the
/// prior; chosen on the tuning logs (1e-3 and 3e-2 gave worse free runs).
const RIDGE_PER_ROW: f64 = 1e-2;
/// Fixed ridge weight towards the prior [rows of evidence]: it decides a fit on a few minutes of
/// road and fades behind an hour of rows.
const PRIOR_ROWS: f64 = 200.0;
/// Preview windows ahead of the truck [s of travel at the current speed].
const PREVIEW_NEAR_S: f64 = 20.0;
const PREVIEW_FAR_S: f64 = 60.0;
/// Free-run steps between two refreshes of the preview grades.
const PREVIEW_REFRESH: usize = 5;
/// Half length over which the grade under the truck is averaged [m]: about half a truck.
const GRADE_HALF_M: f64 = 10.0;
/// Grade hinges [fraction]: a truck holds its speed on gentle grades and not on steep ones.
const HINGES: [f64; 3] = [0.005, 0.015, 0.03];
/// Largest speed change per second the free run may take [m/s^2]: beyond a truck's traction
/// and service braking comfort, so only a diverging map reaches it.
const MAX_ACCEL: f64 = 1.0;
/// The free run stays within the observed speed range widened by this much above [m/s] (a cap
/// downhill is a cap) and below (a climb steeper than any seen yet takes the truck slower than
/// any speed seen: at its power limit 1 % more grade costs several m/s).
const RANGE_SLACK_UP: f64 = 0.5;
const RANGE_SLACK_DOWN: f64 = 3.0;
/// Road counts as level for the set-speed estimate where the grade under the truck and the
/// 20 s preview are both within this [fraction]: a 60 t truck holds 80 km/h up 0.5 %.
const LEVEL_GRADE: f64 = 0.005;
/// Level rows needed before the set speed is estimated from them alone (two minutes).
const LEVEL_ROWS: usize = 120;
/// Newest rows whose mean residual against the fitted map is the map's local error [rows]:
/// long enough that the smoothed radar noise averages to about 0.005 m/s^2, short enough to be
/// all on one grade of a hill.
const LOCAL_ERROR_ROWS: usize = 30;
/// The local error is measured only where those rows' grades under the truck span at most this,
/// and added to the free run only while the predicted grade stays this close to their mean
/// [fraction]: it is the map's error at this grade (a leader that holds more speed up this
/// climb than the map learned on others), not a law for the next hill.
const LOCAL_ERROR_GRADE_BAND: f64 = 0.005;
/// Largest local error added [m/s^2]: above a mis-learned climb equilibrium's (a 38 t CC
/// leader holding 20.1 m/s up 3.1 % where the map settled at 19.3 m/s: 0.03-0.045 m/s^2), well
/// below a gear shift's dip, so one surprise does not steer the whole horizon.
const LOCAL_ERROR_MAX: f64 = 0.05;

/// Speed above the set speed from which a climb is met coasting [m/s]: no speed keeper pushes
/// above its set speed, so a truck that arrives at a climb with overspeed loses it to gravity
/// first; the ramp from 0 keeps the free run from chattering at the set speed.
const COAST_DV: f64 = 0.5;

/// Grade-dependent inputs of one row, computed once when it is observed.
#[derive(Debug, Clone, Copy)]
struct Grades {
    here: f64,
    near: f64,
    far: f64,
}

impl Grades {
    fn at(road: &Road, s: f64, v: f64) -> Grades {
        let v = v.max(1.0);
        Grades {
            here: road.mean_grade(s - GRADE_HALF_M, s + GRADE_HALF_M),
            near: road.mean_grade(s, s + v * PREVIEW_NEAR_S),
            far: road.mean_grade(s + v * PREVIEW_NEAR_S, s + v * PREVIEW_FAR_S),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Row {
    v: f64,
    grades: Grades,
    /// Smoothed speed change to the next second [m/s].
    dv_next: f64,
}

/// The features of a state (grades in percent so that all are of order 1).
fn features(v: f64, v_set: f64, g: &Grades) -> Vector {
    let dv = v - v_set;
    let pct = 100.0;
    let here = g.here;
    Vector::from_column_slice(&[
        1.0,
        dv,
        dv.max(0.0),
        pct * here,
        pct * (here - HINGES[0]).max(0.0),
        pct * (here - HINGES[1]).max(0.0),
        pct * (here - HINGES[2]).max(0.0),
        pct * (here + HINGES[0]).min(0.0),
        pct * (here + HINGES[1]).min(0.0),
        pct * (here + HINGES[2]).min(0.0),
        pct * here * dv,
        pct * here.min(0.0) * dv.max(0.0),
        pct * g.near,
        pct * g.far,
        pct * g.near.max(0.0),
        pct * g.far.max(0.0),
        pct * here.max(0.0) * (dv.max(0.0) / COAST_DV).min(1.0),
    ])
}

#[derive(Debug, Clone)]
struct Fitted {
    theta: Vector,
    v_set: f64,
    v_lo: f64,
    v_hi: f64,
}

/// The kernel mode of the speeds on level road, with [`LEVEL_ROWS`] of them.
fn set_speed_of(rows: &VecDeque<Row>) -> Option<f64> {
    let level: Vec<f64> = rows
        .iter()
        .filter(|r| r.grades.here.abs() <= LEVEL_GRADE && r.grades.near.abs() <= LEVEL_GRADE)
        .map(|r| r.v)
        .collect();
    (level.len() >= LEVEL_ROWS).then(|| stats::kernel_mode_of(&level, 0.05, 0.2))
}

pub struct LearnedMap {
    road: RoadMap,
    /// Raw observations awaiting smoothing (the last 2 * SMOOTH_HALF + 2).
    recent: VecDeque<Observation>,
    rows: VecDeque<Row>,
    since_fit: usize,
    fitted: Option<Fitted>,
    last: Option<Observation>,
}

impl LearnedMap {
    pub fn new(road: RoadMap) -> Self {
        LearnedMap {
            road,
            recent: VecDeque::new(),
            rows: VecDeque::new(),
            since_fit: 0,
            fitted: None,
            last: None,
        }
    }

    /// Adds the row of the sample `SMOOTH_HALF + 1` back once its smoothed successor exists.
    fn add_row(&mut self) {
        let w = 2 * SMOOTH_HALF + 1;
        if self.recent.len() < w + 1 {
            return;
        }
        let mean = |from: usize| {
            self.recent
                .iter()
                .skip(from)
                .take(w)
                .map(|o| o.v)
                .sum::<f64>()
                / w as f64
        };
        let (v0, v1) = (mean(0), mean(1));
        let centre = self.recent[SMOOTH_HALF];
        // Only consecutive seconds: a gap breaks the one-second difference.
        let span = self.recent[w].t - self.recent[0].t;
        if (span - w as f64).abs() > 0.5 {
            return;
        }
        if self.rows.len() >= ROWS_KEPT {
            self.rows.pop_front();
        }
        self.rows.push_back(Row {
            v: v0,
            grades: Grades::at(&self.road, centre.s, v0),
            dv_next: v1 - v0,
        });
    }

    fn refit(&mut self) {
        let speeds: Vec<f64> = self.rows.iter().map(|r| r.v).collect();
        let v_set =
            set_speed_of(&self.rows).unwrap_or_else(|| stats::kernel_mode_of(&speeds, 0.05, 0.2));
        let v_lo = speeds.iter().copied().fold(f64::INFINITY, f64::min);
        let v_hi = speeds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut ata = Matrix::zeros();
        let mut aty = Vector::zeros();
        for r in &self.rows {
            let phi = features(r.v, v_set, &r.grades);
            ata += phi * phi.transpose();
            aty += phi * r.dv_next;
        }
        // Minimises |A theta - y|^2 + r |theta|^2 + p |theta - theta0|^2: the ridge r grows with
        // the rows and shrinks towards constant speed, the prior's weight p is fixed (pulling
        // the ridge part to the prior too measured worse on the tuning logs: CC leaders' 60-150 s
        // RMSE -71 % instead of -75 % against constant).
        let ridge = RIDGE_PER_ROW * self.rows.len() as f64;
        let theta0 = prior::physics_prior();
        for i in 1..FEATURES {
            ata[(i, i)] += ridge + PRIOR_ROWS;
            aty[i] += PRIOR_ROWS * theta0[i];
        }
        if let Some(ch) = ata.cholesky() {
            self.fitted = Some(Fitted {
                theta: ch.solve(&aty),
                v_set,
                v_lo: v_lo - RANGE_SLACK_DOWN,
                v_hi: v_hi + RANGE_SLACK_UP,
            });
        }
    }

    /// The map's mean error over the newest [`LOCAL_ERROR_ROWS`] rows and the grade they lie on, if
    /// they lie on one grade: offset-free prediction, as a disturbance observer gives an MPC.
    fn local_error(&self, f: &Fitted) -> Option<(f64, f64)> {
        if self.rows.len() < LOCAL_ERROR_ROWS {
            return None;
        }
        let newest = self.rows.iter().rev().take(LOCAL_ERROR_ROWS);
        let (lo, hi) = newest
            .clone()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r.grades.here), hi.max(r.grades.here))
            });
        if hi - lo > LOCAL_ERROR_GRADE_BAND {
            return None;
        }
        let residual: f64 = newest
            .map(|r| r.dv_next - f.theta.dot(&features(r.v, f.v_set, &r.grades)))
            .sum::<f64>()
            / LOCAL_ERROR_ROWS as f64;
        Some((
            residual.clamp(-LOCAL_ERROR_MAX, LOCAL_ERROR_MAX),
            0.5 * (lo + hi),
        ))
    }

    /// The map free-run along the road from the newest smoothed speed, with `local` (the map's
    /// error and the grade it was measured on) added wherever the road keeps that grade.
    fn free_run(&self, horizon: &Horizon, mut local: Option<(f64, f64)>) -> Trajectory {
        let Some(obs) = self.last else {
            return Trajectory::default();
        };
        let Some(f) = self.fitted.as_ref().filter(|_| self.is_trained()) else {
            return ConstantSpeed::from_observation(&obs, horizon);
        };
        // Start from the newest samples' local line at the newest time: the radar noise of one
        // sample would otherwise persist over the whole horizon, and a plain mean lags an
        // accelerating leader by half its span.
        let v0 = super::current_speed(self.recent.iter().map(|o| (o.t, o.v))).unwrap_or(obs.v);
        let road: &Road = &self.road;
        let mut v = v0;
        let mut grades = Grades::at(road, obs.s, v0);
        integrate(obs.t, obs.s, v0, 1.0, horizon, |s_prev, k| {
            // The previews average 20-60 s of road and move little in a few seconds: refreshed
            // every PREVIEW_REFRESH steps, the grade under the truck every step.
            if k % PREVIEW_REFRESH == 0 {
                grades = Grades::at(road, s_prev, v);
            } else {
                grades.here = road.mean_grade(s_prev - GRADE_HALF_M, s_prev + GRADE_HALF_M);
            }
            let mut dv = f.theta.dot(&features(v, f.v_set, &grades));
            // Only on the stretch where it was measured: once the road leaves that grade the
            // next stretch of it is another hill (a thesis-mode free run meets many).
            if let Some((error, grade)) = local {
                if (grades.here - grade).abs() <= LOCAL_ERROR_GRADE_BAND {
                    dv += error;
                } else {
                    local = None;
                }
            }
            v = (v + dv.clamp(-MAX_ACCEL, MAX_ACCEL)).clamp(f.v_lo, f.v_hi);
            v
        })
    }

    /// The estimated set speed [m/s], once fitted.
    pub fn set_speed(&self) -> Option<f64> {
        self.fitted.as_ref().map(|f| f.v_set)
    }
}

impl Predictor for LearnedMap {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn observe(&mut self, obs: &Observation) {
        if !obs.is_finite() {
            return;
        }
        self.last = Some(*obs);
        if self.recent.len() > 2 * SMOOTH_HALF + 1 {
            self.recent.pop_front();
        }
        self.recent.push_back(*obs);
        self.add_row();
        self.since_fit += 1;
        if self.rows.len() >= ROWS_TO_FIT
            && (self.fitted.is_none() || self.since_fit >= REFIT_EVERY)
        {
            self.since_fit = 0;
            self.refit();
        }
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let local = self.fitted.as_ref().and_then(|f| self.local_error(f));
        self.free_run(horizon, local)
    }

    fn is_trained(&self) -> bool {
        self.fitted.is_some() && self.rows.len() >= ROWS_TO_TRUST
    }

    fn estimates(&self) -> Estimates {
        Estimates {
            v_cc: self.set_speed(),
            ..Estimates::default()
        }
    }

    fn sample_period_s(&self) -> Option<f64> {
        Some(1.0)
    }

    fn reset(&mut self) {
        *self = LearnedMap::new(self.road.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::RoadBuilder;
    use std::sync::Arc;

    /// A leader no predictor here models: it pulls to 22 m/s with gain 0.05 /s and loses
    /// 0.2 m/s^2 per % of grade above 1 %, 1 s samples without noise.
    fn drive(road: &Road, seconds: usize) -> Vec<Observation> {
        drive_losing(road, seconds, |_| 20.0)
    }

    /// As [`drive`], losing `climb_loss(s)` m/s^2 per unit of grade above 1 % at `s`.
    fn drive_losing(
        road: &Road,
        seconds: usize,
        climb_loss: impl Fn(f64) -> f64,
    ) -> Vec<Observation> {
        let (mut s, mut v) = (road.start(), 22.0);
        (0..seconds)
            .map(|k| {
                let o = Observation { t: k as f64, s, v };
                let g = road.grade(s);
                let dv = 0.05 * (22.0 - v) - climb_loss(s) * (g - 0.01).max(0.0)
                    + 10.0 * (-g - 0.01).max(0.0);
                s += v + 0.5 * dv;
                v += dv;
                o
            })
            .collect()
    }

    #[test]
    fn the_set_speed_is_the_speed_held_on_level_road_not_a_crawl_up_a_long_climb() {
        let row = |v: f64, grade: f64| Row {
            v,
            grades: Grades {
                here: grade,
                near: grade,
                far: grade,
            },
            dv_next: 0.0,
        };
        // 400 s crawling up 6 % at 9.5 m/s, 600 s on level road spread over 21.5-22.5 m/s:
        // the crawl is the sharper peak of all the speeds.
        let mut rows: VecDeque<Row> = (0..400).map(|_| row(9.5, 0.06)).collect();
        rows.extend((0..600).map(|k| row(21.5 + (k % 100) as f64 / 100.0, 0.002)));
        let all: Vec<f64> = rows.iter().map(|r| r.v).collect();
        assert!((stats::kernel_mode_of(&all, 0.05, 0.2) - 9.5).abs() < 0.1);
        // Within the level speeds' spread of their centre.
        let v_set = set_speed_of(&rows).unwrap();
        assert!((v_set - 22.0).abs() <= 0.5, "{v_set}");
        // Too little level road: no estimate from it.
        rows.truncate(400 + LEVEL_ROWS - 1);
        assert!(set_speed_of(&rows).is_none());
    }

    #[test]
    fn learns_an_unknown_speed_law_from_the_grades_and_beats_constant_speed() {
        let road = Arc::new(
            RoadBuilder::new("hills", 10.0)
                .flat(1000.0)
                .hills(40, 1000.0, 0.03, 1500.0)
                .build(),
        );
        let obs = drive(&road, 4000);
        let mut p = LearnedMap::new(road.clone());
        assert!(!p.is_trained());
        let h = Horizon {
            length_s: 60.0,
            dt: 1.0,
        };
        let (mut e_model, mut e_const) = (0.0, 0.0);
        for (k, o) in obs.iter().enumerate() {
            p.observe(o);
            if k >= 2000 && k + 60 < obs.len() && k % 10 == 0 {
                assert!(p.is_trained());
                let truth = obs[k + 60].v;
                e_model += (p.predict(&h).v[60] - truth).powi(2);
                e_const += (o.v - truth).powi(2);
            }
        }
        // The law is within the features' span: the 60 s error falls far below constant speed's.
        assert!(e_model < 0.25 * e_const, "{e_model} vs {e_const}");
        let v_set = p.set_speed().unwrap();
        assert!((v_set - 22.0).abs() < 0.5, "{v_set}");
    }

    #[test]
    fn a_leader_meeting_a_climb_above_its_set_speed_is_predicted_to_coast_off_the_overspeed() {
        // A leader that pulls to 22 m/s, gathers speed down a 2 % descent up to a 23.5 m/s cap
        // and, above its set speed on a climb, pushes nothing: gravity and 0.05 m/s^2 of
        // resistance take the overspeed in about 6 s. Before this valley it has driven only
        // level road, so only the prior speaks of climbs met with overspeed.
        let road = Arc::new(
            RoadBuilder::new("level then a valley", 10.0)
                .flat(5000.0)
                .hill(1500.0, -0.02)
                .flat(3000.0)
                .build(),
        );
        let (mut s, mut v) = (road.start(), 22.0);
        let obs: Vec<Observation> = (0..400)
            .map(|k| {
                let o = Observation { t: k as f64, s, v };
                let g = road.grade(s);
                let dv = if g < -0.01 {
                    (10.0 * (-g - 0.01)).min(23.5 - v)
                } else if g > 0.0 && v > 22.0 {
                    -9.81 * g - 0.05
                } else {
                    0.05 * (22.0 - v)
                };
                s += v + 0.5 * dv;
                v += dv;
                o
            })
            .collect();
        let bottom = obs.iter().position(|o| road.grade(o.s) > 0.0).unwrap();
        assert!(obs[bottom].v > 23.3, "{}", obs[bottom].v);
        let mut p = LearnedMap::new(road.clone());
        for o in &obs[..=bottom] {
            p.observe(o);
        }
        assert!(p.is_trained());
        let h = Horizon {
            length_s: 20.0,
            dt: 1.0,
        };
        let predicted = p.predict(&h).v[8];
        let truth = obs[bottom + 8].v;
        // The pull to the set speed alone (0.1 /s) would keep 0.45 of the 1.5 m/s overspeed.
        assert!(truth < 22.2, "{truth}");
        assert!(
            (predicted - truth).abs() < 0.3,
            "predicted {predicted}, truth {truth}"
        );
    }

    #[test]
    fn the_local_error_holds_the_climb_speed_of_a_leader_stronger_than_the_map_learned() {
        // Twelve 3 % hills to learn on, then a 4 km climb of the same grade that the leader
        // takes losing 18 instead of 20 m/s^2 per unit grade above 1 %: its climb speed is
        // 22 - 0.36 / 0.05 = 14.8 m/s where the map learned 22 - 0.4 / 0.05 = 14 m/s.
        let road = Arc::new(
            RoadBuilder::new("hills then a long climb", 10.0)
                .flat(1000.0)
                .hills(12, 1000.0, 0.03, 1500.0)
                .ramp(4000.0, 0.03)
                .flat(3000.0)
                .build(),
        );
        let climb_from = 1000.0 + 12.0 * 3500.0;
        let obs = drive_losing(&road, 4000, |s| if s >= climb_from { 18.0 } else { 20.0 });
        let mut p = LearnedMap::new(road.clone());
        let h = Horizon {
            length_s: 60.0,
            dt: 1.0,
        };
        let first_on_climb = obs.iter().position(|o| o.s >= climb_from).unwrap();
        // 100 s up the climb the leader is within 0.1 m/s of its climb speed (time constant
        // 20 s) and the 60 s ahead are still on it (14.8 m/s x 160 s < 4 km).
        let at = first_on_climb + 100;
        for o in &obs[..=at] {
            p.observe(o);
        }
        let truth = obs[at + 60].v;
        assert!((truth - 14.8).abs() < 0.1, "{truth}");
        let with = p.predict(&h).v[60];
        let without = p.free_run(&h, None).v[60];
        // Without it the map takes the leader down towards the 14 m/s it learned (ridge keeps
        // it off that somewhat); with it the prediction keeps the climb speed the leader shows,
        // to a fraction of the map's own error.
        assert!(truth - without > 0.3, "without {without}, truth {truth}");
        assert!(
            (with - truth).abs() < 0.25 * (truth - without),
            "with {with}, without {without}, truth {truth}"
        );
        // On level road after the climb the error measured on it is not applied.
        let mut q = LearnedMap::new(road.clone());
        let level = obs.iter().position(|o| o.s >= climb_from + 4000.0).unwrap() + 60;
        for o in &obs[..=level] {
            q.observe(o);
        }
        let f = q.fitted.as_ref().unwrap();
        assert!(q
            .local_error(f)
            .is_none_or(|(_, grade)| grade.abs() < LOCAL_ERROR_GRADE_BAND));
    }
}
