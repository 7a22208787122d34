//! `truck_prior`: what a follower may assume about the truck ahead before it has learned
//! anything about it: a truck of its own make (mass, drag, engine, gearbox) driven by cruise
//! control with downhill speed control. It holds its cruise speed where its engine can, loses
//! speed on climbs its full power cannot hold, and on descents steeper than coasting in gear
//! holds it rolls faster, up to a downhill cap. The cruise speed and the cap start as the
//! follower's own and are taken from what the radar shows once it has shown enough level road
//! (see [`SpeedEstimates`]).
//!
//! Why not constant speed until a model is trained: constant speed has the leader holding 80
//! km/h down a 3.6 % descent while the follower, rolling faster, brakes to keep its gap, and it
//! has the leader holding its speed up a climb the follower then plans a charge for. The
//! learning predictors need 300-700 s of a leader before they are trusted (SUMO hilly20, issue
//! 12), a third to two thirds of that trip.
//!
//! A truck ahead may also run a look-ahead cruise control, which coasts into a dip before a
//! descent that a CC truck only rolls down: the prior holds a second model, a truck of the same
//! make under our [`LookAheadCruiseControl`] with the same estimated speeds. Why: behind an LACC
//! (SUMO hilly20, seed 1) the first follower braked 1.83x its leader's energy before its
//! predictor was trained (743 s) and 0.79x after; with the CC model alone it brakes at the
//! leader's coasting dips it did not expect.
//!
//! The prior is a guess about a truck nobody described, so it scores its own predictions like
//! the grey box does ([`SelfCheck`]): every 10 s it stores each model's 150 s prediction and
//! later compares them with what was measured, next to constant speed. The CC model answers
//! until the look-ahead model's errors are clearly smaller where the two disagree
//! ([`ModelDuel`]); while the answering model is the worse of it and constant speed, the other
//! trusted model answers, and with neither trusted it predicts constant speed (`is_trained`
//! false).

use std::collections::VecDeque;

use super::switched_greybox::push_capped;
use super::switched_greybox::self_check::{DuePoints, SelfCheck, Validation};
use super::{interp, ConstantSpeed, Horizon, Observation, Predictor, RoadMap, Trajectory};
use crate::control::{LaccConfig, LookAheadCruiseControl, SetSpeeds, TargetController};
use crate::road::Slope;
use crate::sysid::stats::{self, Histogram, LsLine};
use crate::vehicle::{Truck, TruckParams};

/// Speed grid of the force tables [m/s] (the tables cover 0 to the EU truck limiter and a margin).
const TABLE_DV: f64 = 0.25;
const TABLE_MAX_V: f64 = 30.0;
/// Downhill cap above an estimated cruise speed while no higher speed was seen [m/s]: 4 km/h,
/// the offset of our presets' CC+DHSC (80 / 84 km/h); a leader seen faster raises it.
const DHSC_OFFSET_MPS: f64 = 4.0 / 3.6;
/// Time constant of the predicted return to the cruise speed from below [s]. Nobody told us the
/// leader's cruise control gains, and the follower's cost of a wrong guess is lopsided: a leader
/// predicted to pull away at full load that does not is braked for (an LACC coasting at 21 m/s
/// below its 22.2 m/s set speed, predicted 1.8 m/s faster within 5 s: hilly20 seed 1, p2_1 at
/// 204 s), one predicted to return slowly that pulls away only opens the gap for a while.
const RECOVERY_TIME_S: f64 = 30.0;
/// No truck is predicted faster than the EU speed limiter of heavy trucks (90 km/h) [m/s].
const SPEED_LIMITER_MPS: f64 = 25.0;
/// Level-road samples needed before they replace the follower's own cruise speed (half a minute
/// at 1 s: the mode's error is then about the radar noise over sqrt(30)), and samples near
/// their mode needed before the mode is the cruise speed.
const MIN_LEVEL_SAMPLES: f64 = 30.0;
/// "Near the mode": within this of it [m/s], twice the radar's speed noise. A cruise speed is a
/// plateau the leader dwells on; level samples spread over transients are not one, and until
/// one shows, their median stands in. Why: an LACC leader speeding up before a climb and
/// rolling out of dips gave 30 level samples between 18.7 and 23.4 m/s in its first 200 s
/// whose mode, 23.0 m/s, became its cruise speed (set 22.2, median 22.5; hilly20 seed 1,
/// p2_0): the prior then expected it to pull away where it coasted, and its follower braked at
/// the robust gap bound (290-330 s). Why not the own cruise speed until a plateau: right when
/// the leaders drive at the followers' 80 km/h, but with leaders at 75 km/h (`scripts/
/// set-speed-variant.sh DIR 75`, seeds 1-3) the saving fell from 3.37 % to 2.45 %; with the
/// median 3.42 % (80 km/h: 3.96 / 4.30 / 4.03 %, 85 km/h: 2.30 / 2.53 / 2.49 %: the 30-sample
/// mode / own speed / median).
const LEVEL_PLATEAU_MPS: f64 = 0.25;
/// Histogram bin [m/s] and kernel std [m/s] of the cruise-speed mode: well below the radar's
/// 0.125 m/s noise and about it.
const HIST_BIN: f64 = 0.05;
const MODE_STD: f64 = 0.15;
/// Samples of the local line that takes the radar noise off the current speed (5 s, as the grey
/// box's) and of the smoothed speed whose maximum raises the downhill cap.
const CURRENT_SPEED_SAMPLES: usize = 5;
/// Step of the predictions stored for the self-check [s]: its points are 10 s apart.
const CHECK_DT_S: f64 = 10.0;
/// Longest integration step of the look-ahead model's truck [s] (its cruise control's PI loops
/// and RK4 are stable and within a few cm/s of the 0.1 s leader simulation at it).
const LOOKAHEAD_SIM_DT_S: f64 = 0.5;
/// The look-ahead model is simulated (a few ms: its controller re-plans every simulated second)
/// only every [`LOOKAHEAD_REFRESH_S`], or sooner when the measured speed has left the cached run
/// by [`LOOKAHEAD_DRIFT_MPS`] (about twice the radar noise left on the smoothed speed) or the
/// speed estimates moved; predictions in between start from the cached run where the leader is.
const LOOKAHEAD_REFRESH_S: f64 = 10.0;
const LOOKAHEAD_DRIFT_MPS: f64 = 0.25;
/// Re-plan period of the look-ahead model's controller [s]: twice the controller's own, half
/// its look-ahead runs (hilly20 seeds 1-3: saving 3.54 % against 3.61 % at 1 s, seed noise).
const LOOKAHEAD_REPLAN_S: f64 = 2.0;
/// A change of the speed estimates that calls for a new run [m/s]: the cruise-speed mode moves
/// by hundredths with every level sample, well below the radar noise.
const LOOKAHEAD_SPEEDS_TOLERANCE_MPS: f64 = 0.05;
/// The cached run covers the MPC's and the self-check's 150 s horizon after the longest wait
/// for a refresh.
const LOOKAHEAD_RUN_S: f64 = 150.0 + LOOKAHEAD_REFRESH_S + 2.0;
/// The measured speed's offset from the cached run fades out of the prediction with this time
/// constant [s], the prior's return time to the cruise speed.
const LOOKAHEAD_OFFSET_FADE_S: f64 = RECOVERY_TIME_S;
/// The two models' predictions disagree at a point when they are this far apart [m/s]: over
/// twice the radar noise, so that the errors there are the models' and not the radar's.
const DISAGREEMENT_MPS: f64 = 0.3;
/// Disagreeing points scored before the preference may move (two checks' worth of a dip).
const DUEL_MIN_POINTS: f64 = 10.0;
/// Forgetting time constant of the duel's scores [s], the self-check's.
const DUEL_TAU_S: f64 = 300.0;
/// The look-ahead model takes over from the CC model when its squared errors where they
/// disagree are below this fraction of the CC model's, and hands back above its inverse.
const SWITCH_RATIO: f64 = 0.9;

/// Wheel forces of the truck in the gear it would use, tabulated over speed.
#[derive(Debug, Clone)]
struct Forces {
    /// Full-load traction over all gears [N].
    full: Vec<f64>,
    /// Coasting in top gear: the engine's drag torque at the wheels [N, negative].
    coast: Vec<f64>,
    /// Equivalent inertia in top gear [kg].
    m_tot: f64,
    /// The truck, for its road resistance.
    params: TruckParams,
}

impl Forces {
    fn of(p: &TruckParams) -> Forces {
        let top = p.top_gear();
        let n = (TABLE_MAX_V / TABLE_DV) as usize + 1;
        let v = |i: usize| i as f64 * TABLE_DV;
        Forces {
            full: (0..n).map(|i| p.max_traction_force(v(i))).collect(),
            coast: (0..n)
                .map(|i| p.k_e(top) * p.coast_torque(v(i), top))
                .collect(),
            m_tot: p.m_tot(top),
            params: p.clone(),
        }
    }

    fn table(t: &[f64], v: f64) -> f64 {
        let x = (v.max(0.0) / TABLE_DV).min((t.len() - 1) as f64);
        let i = (x as usize).min(t.len() - 2);
        let w = x - i as f64;
        t[i] + w * (t[i + 1] - t[i])
    }

    /// Accelerations at full load and coasting [m/s^2].
    fn accelerations(&self, v: f64, slope: Slope) -> (f64, f64) {
        let r = self.params.resistance_on(v, slope);
        (
            (Self::table(&self.full, v) - r) / self.m_tot,
            (Self::table(&self.coast, v) - r) / self.m_tot,
        )
    }
}

/// One step of cruise control with downhill speed control from `v` [m/s] over `dt` [s] on road
/// angle `alpha`: below the cruise speed a gentle recovery ([`RECOVERY_TIME_S`], at most full
/// load, at least coasting; never past it), above it coasting (never below it while full load
/// could hold it), never above the cap unless already there.
fn cc_dhsc_step(forces: &Forces, v: f64, slope: Slope, dt: f64, v_cc: f64, v_cap: f64) -> f64 {
    let (a_full, a_coast) = forces.accelerations(v, slope);
    let next = if v < v_cc {
        let recovery = a_full.min((v_cc - v) / RECOVERY_TIME_S);
        (v + recovery.max(a_coast) * dt).min(v_cc.max(v + a_coast * dt))
    } else {
        let coasting = v + a_coast * dt;
        if coasting >= v_cc {
            coasting
        } else {
            // The descent is over (or it is a climb): the engine holds the cruise speed if it can.
            coasting.max((v + a_full * dt).min(v_cc))
        }
    };
    next.min(v_cap.max(v)).max(0.0)
}

/// The cruise speed (kernel mode of level-road speeds, the follower's own until enough level
/// road was seen) and the downhill cap (also raised by the highest smoothed speed seen).
#[derive(Debug, Clone)]
struct SpeedEstimates {
    own: SetSpeeds,
    level: Histogram,
    /// The cruise speed the level-road speeds give once there are enough of them: their kernel
    /// mode once enough lie near it, their median before. Kept up to date by
    /// [`SpeedEstimates::add_level`] (every prediction asks for it).
    level_cruise: Option<f64>,
    max_smoothed: f64,
}

impl SpeedEstimates {
    fn new(own: SetSpeeds) -> Self {
        SpeedEstimates {
            own,
            level: Histogram::new(0.0, HIST_BIN, (TABLE_MAX_V * 2.0 / HIST_BIN) as usize),
            level_cruise: None,
            max_smoothed: 0.0,
        }
    }

    fn add_level(&mut self, v: f64) {
        self.level.add(v);
        if self.level.total() < MIN_LEVEL_SAMPLES {
            return;
        }
        let mode = self.level.kernel_mode(MODE_STD, 0);
        self.level_cruise = Some(
            if self.level.count_within(mode, LEVEL_PLATEAU_MPS) >= MIN_LEVEL_SAMPLES {
                mode
            } else {
                self.level
                    .value_at(self.level.quantile_bin(0.5) as f64 + 0.5)
            },
        );
    }

    /// Cruise speed and downhill cap [m/s].
    fn set_speeds(&self) -> SetSpeeds {
        let (v_cc, cap) = match self.level_cruise {
            Some(v_cc) => (v_cc, v_cc + DHSC_OFFSET_MPS),
            None => (self.own.v_cc, self.own.v_dhsc),
        };
        let cap = cap.max(self.max_smoothed).min(SPEED_LIMITER_MPS);
        SetSpeeds {
            v_cc,
            v_dhsc: cap.max(v_cc),
        }
    }
}

/// The CC and the look-ahead model scored against each other on the points where their stored
/// predictions disagree ([`DISAGREEMENT_MPS`]). Why only there: on level road both hold the
/// cruise speed, and the look-ahead model's truck (a simulated PI cruise control) tracks a CC
/// leader's transients a little better than the CC model's gentle return, which on errors
/// everywhere made it the choice behind CC leaders before any descent was seen.
#[derive(Debug, Clone, Default)]
struct ModelDuel {
    /// Per stored check, its points waiting: (CC model, look-ahead model) speeds.
    checks: VecDeque<DuePoints<(f64, f64)>>,
    /// Forgotten squared errors (CC, look-ahead) and count of the disagreeing points.
    sse: [f64; 2],
    weight: f64,
    last_t: f64,
    prefers_lookahead: bool,
}

impl ModelDuel {
    /// Stores two predictions made at the same time on the same points.
    fn store(&mut self, cc: &Trajectory, lookahead: &Trajectory) {
        let mut points = DuePoints::default();
        for k in 1..cc.len().min(lookahead.len()) {
            points.push(cc.t[k], (cc.v[k], lookahead.v[k]));
        }
        // Every check whose points can still mature, plus slack.
        let cap = (SelfCheck::HORIZON_S / CHECK_DT_S) as usize + 3;
        push_capped(&mut self.checks, points, cap);
    }

    /// Scores the matured points where the models disagree and updates the preference.
    fn score(&mut self, obs: &Observation) {
        let f = (-(obs.t - self.last_t).max(0.0) / DUEL_TAU_S).exp();
        self.sse = self.sse.map(|e| e * f);
        self.weight *= f;
        self.last_t = obs.t;
        let (sse, weight) = (&mut self.sse, &mut self.weight);
        for c in self.checks.iter_mut() {
            c.mature(obs.t, |(cc, la)| {
                if (cc - la).abs() > DISAGREEMENT_MPS {
                    sse[0] += (cc - obs.v).powi(2);
                    sse[1] += (la - obs.v).powi(2);
                    *weight += 1.0;
                }
            });
        }
        self.checks.retain(|c| !c.is_empty());
        if self.weight >= DUEL_MIN_POINTS {
            let [cc, la] = self.sse;
            self.prefers_lookahead = if self.prefers_lookahead {
                la * SWITCH_RATIO <= cc
            } else {
                la < cc * SWITCH_RATIO
            };
        }
    }
}

/// The two trucks the prior can assume ahead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Driver {
    CruiseControl,
    LookAhead,
}

pub struct TruckPrior {
    road: RoadMap,
    forces: Forces,
    recent: VecDeque<Observation>,
    speeds: SpeedEstimates,
    /// Self-checks of the CC and the look-ahead model, scored on the same points.
    cc_check: SelfCheck,
    lookahead_check: SelfCheck,
    /// Which model was right where the two disagreed.
    duel: ModelDuel,
    /// The look-ahead model's last simulated run.
    lookahead: Option<LookaheadRun>,
    /// The look-ahead model's controller, built once for the truck (copied for each run).
    lookahead_controller: LookAheadCruiseControl,
}

/// A simulated run of the look-ahead model and the speeds it was simulated with.
#[derive(Debug, Clone)]
struct LookaheadRun {
    run: Trajectory,
    speeds: SetSpeeds,
}

impl TruckPrior {
    /// The prior of a truck made like `own` (the follower's parameters) with `own_speeds` (the
    /// follower's cruise and downhill speeds) until the leader's are seen.
    pub fn new(road: RoadMap, own: &TruckParams, own_speeds: SetSpeeds) -> TruckPrior {
        TruckPrior {
            road,
            forces: Forces::of(own),
            recent: VecDeque::with_capacity(CURRENT_SPEED_SAMPLES + 1),
            speeds: SpeedEstimates::new(own_speeds),
            cc_check: SelfCheck::default(),
            lookahead_check: SelfCheck::default(),
            duel: ModelDuel::default(),
            lookahead: None,
            lookahead_controller: LookAheadCruiseControl::with_config(
                own_speeds,
                LaccConfig {
                    replan_s: LOOKAHEAD_REPLAN_S,
                    ..LaccConfig::default()
                },
            )
            .for_truck(own),
        }
    }

    /// The noise-reduced speed now: the local line through the last samples at the last time.
    fn current(&self) -> Option<Observation> {
        let last = *self.recent.back()?;
        let line = LsLine::fit(self.recent.iter().map(|o| (o.t, o.v)))?;
        Some(Observation {
            v: line.at(last.t).max(0.0),
            ..last
        })
    }

    /// The CC + DHSC model's prediction, whatever the self-check says.
    fn cc_prediction(&self, now: &Observation, horizon: &Horizon) -> Trajectory {
        let SetSpeeds {
            v_cc,
            v_dhsc: v_cap,
        } = self.speeds.set_speeds();
        let n = horizon.points();
        let dt = horizon.dt;
        let mut v = Vec::with_capacity(n);
        let (mut s, mut vk) = (now.s, now.v);
        v.push(vk);
        for _ in 1..n {
            // The grade half a step ahead: the mean over the step's path.
            let slope = self.road.slope(s + 0.5 * vk * dt);
            let next = cc_dhsc_step(&self.forces, vk, slope, dt, v_cc, v_cap);
            s += 0.5 * (vk + next) * dt;
            vk = next;
            v.push(vk);
        }
        Trajectory::from_speeds(now.t, now.s, dt, v)
    }

    /// The look-ahead model's run over `length_s` from `now` at 1 s: the truck of the
    /// follower's make under our LACC with the estimated speeds, simulated from the speed now
    /// (its mode decided afresh, as the controller's first re-plan does).
    fn simulate_lookahead(&self, now: &Observation, length_s: f64) -> LookaheadRun {
        let speeds = self.speeds.set_speeds();
        let mut controller = self.lookahead_controller.clone();
        controller.speeds = speeds;
        let mut truck = Truck::new(self.forces.params.clone(), now.s, now.v);
        let substeps = (1.0 / LOOKAHEAD_SIM_DT_S).ceil();
        let dt = 1.0 / substeps;
        let n = length_s.ceil() as usize + 1;
        let mut run = Trajectory {
            t: Vec::with_capacity(n),
            s: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            std: None,
        };
        let mut t = now.t;
        for k in 0..n {
            run.t.push(now.t + k as f64);
            run.s.push(truck.s);
            run.v.push(truck.v.min(SPEED_LIMITER_MPS));
            for _ in 0..substeps as usize {
                let cmd = controller.command(&truck, &self.road, t, dt);
                truck.step(&self.road, &cmd, dt);
                t += dt;
            }
        }
        LookaheadRun { run, speeds }
    }

    /// The cached run's time where the leader is now, and the measured speed's offset from it;
    /// none where `now` is off its road span.
    fn on_cached_run(&self, now: &Observation) -> Option<(&LookaheadRun, f64, f64)> {
        let cached = self.lookahead.as_ref()?;
        let r = &cached.run;
        let (first, last) = (*r.s.first()?, *r.s.last()?);
        if now.s < first || now.s > last {
            return None;
        }
        let t_at = interp(&r.s, &r.t, now.s);
        Some((cached, t_at, now.v - r.speed_at(t_at)))
    }

    /// Whether the cached run must be simulated again at `now`: none yet, too old, left by the
    /// measured speed, or made with other speed estimates.
    fn lookahead_stale(&self, now: &Observation) -> bool {
        let Some((cached, t_at, offset)) = self.on_cached_run(now) else {
            return true;
        };
        let now_speeds = self.speeds.set_speeds();
        t_at - cached.run.t[0] >= LOOKAHEAD_REFRESH_S
            || offset.abs() > LOOKAHEAD_DRIFT_MPS
            || (cached.speeds.v_cc - now_speeds.v_cc).abs() > LOOKAHEAD_SPEEDS_TOLERANCE_MPS
            || (cached.speeds.v_dhsc - now_speeds.v_dhsc).abs() > LOOKAHEAD_SPEEDS_TOLERANCE_MPS
    }

    /// The look-ahead model's prediction: the cached run from where the leader is on it, with
    /// the measured speed's offset fading out; a fresh simulation where the run does not cover
    /// the horizon.
    fn lookahead_prediction(&self, now: &Observation, horizon: &Horizon) -> Trajectory {
        let n = horizon.points();
        let length = (n.max(1) - 1) as f64 * horizon.dt;
        let fresh;
        let (run, t_at, offset) = match self.on_cached_run(now) {
            Some((cached, t_at, offset))
                if t_at + length <= *cached.run.t.last().expect("non-empty run") =>
            {
                (&cached.run, t_at, offset)
            }
            _ => {
                fresh = self.simulate_lookahead(now, length);
                (&fresh.run, now.t, 0.0)
            }
        };
        let v = (0..n)
            .map(|k| {
                let tau = k as f64 * horizon.dt;
                let fade = (-tau / LOOKAHEAD_OFFSET_FADE_S).exp();
                (run.speed_at(t_at + tau) + offset * fade).max(0.0)
            })
            .collect();
        Trajectory::from_speeds(now.t, now.s, horizon.dt, v)
    }

    fn prediction_of(&self, driver: Driver, now: &Observation, horizon: &Horizon) -> Trajectory {
        match driver {
            Driver::CruiseControl => self.cc_prediction(now, horizon),
            Driver::LookAhead => self.lookahead_prediction(now, horizon),
        }
    }

    /// The model that answers: the preferred one if its self-check trusts it, else the other if
    /// its self-check does, else none (constant speed).
    fn answering(&self) -> Option<Driver> {
        let (first, second) = if self.duel.prefers_lookahead {
            (Driver::LookAhead, Driver::CruiseControl)
        } else {
            (Driver::CruiseControl, Driver::LookAhead)
        };
        [first, second]
            .into_iter()
            .find(|&d| self.validation_of(d).trusts_model())
    }

    fn validation_of(&self, driver: Driver) -> Validation {
        match driver {
            Driver::CruiseControl => self.cc_check.validation(),
            Driver::LookAhead => self.lookahead_check.validation(),
        }
    }

    /// Which model answers now (for traces and tests): "cc", "lookahead" or "constant".
    pub fn answering_model(&self) -> &'static str {
        match self.answering() {
            Some(Driver::CruiseControl) => "cc",
            Some(Driver::LookAhead) => "lookahead",
            None => "constant",
        }
    }
}

impl Predictor for TruckPrior {
    fn name(&self) -> &'static str {
        "truck_prior"
    }

    fn observe(&mut self, obs: &Observation) {
        if !obs.is_finite() || self.recent.back().is_some_and(|l| obs.t <= l.t) {
            return;
        }
        if self.recent.len() >= CURRENT_SPEED_SAMPLES {
            self.recent.pop_front();
        }
        self.recent.push_back(*obs);
        if stats::is_level(self.road.angle(obs.s)) {
            self.speeds.add_level(obs.v);
        }
        let Some(now) = self.current() else { return };
        if self.recent.len() == CURRENT_SPEED_SAMPLES {
            // The mean, not the line's end: at a crest or at the downhill cap the line
            // overshoots, and a cap raised to 24 m/s by it had the follower expect a leader
            // held at 23.3 m/s to pull away (hilly20 seed 1, 200-240 s).
            let mean = self.recent.iter().map(|o| o.v).sum::<f64>() / self.recent.len() as f64;
            self.speeds.max_smoothed = self.speeds.max_smoothed.max(mean);
        }
        if self.lookahead_stale(&now) {
            self.lookahead = Some(self.simulate_lookahead(&now, LOOKAHEAD_RUN_S));
        }
        self.cc_check.score(obs);
        self.lookahead_check.score(obs);
        self.duel.score(obs);
        if self.cc_check.due(now.t) {
            let h = Horizon {
                length_s: SelfCheck::HORIZON_S,
                dt: CHECK_DT_S,
            };
            let cc = self.cc_prediction(&now, &h);
            let lookahead = self.lookahead_prediction(&now, &h);
            self.duel.store(&cc, &lookahead);
            self.cc_check.store(now.t, Some(cc));
            self.lookahead_check.store(now.t, Some(lookahead));
        }
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some(now) = self.current() else {
            return Trajectory::default();
        };
        match self.answering() {
            Some(driver) => self.prediction_of(driver, &now, horizon),
            None => ConstantSpeed::from_observation(
                self.recent.back().expect("current exists"),
                horizon,
            ),
        }
    }

    /// Trusted from the first sample until the checked errors of both models exceed constant
    /// speed's.
    fn is_trained(&self) -> bool {
        self.answering().is_some()
    }

    /// Counted in samples of about 1 s (the level-road histogram, the 5-sample speed line).
    fn sample_period_s(&self) -> Option<f64> {
        Some(1.0)
    }

    fn reset(&mut self) {
        self.recent.clear();
        self.speeds = SpeedEstimates::new(self.speeds.own);
        self.cc_check = SelfCheck::default();
        self.lookahead_check = SelfCheck::default();
        self.duel = ModelDuel::default();
        self.lookahead = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first 31 level-road speeds of hilly20 seed 1's LACC leader (p2_0, set 22.22 m/s, 1 s
    /// samples from 58 s): a speed-up before a climb and two dips, no cruise. Sorted, the 16th
    /// is 22.51.
    const LACC_LEVEL_SPEEDS: [f64; 31] = [
        22.24, 22.19, 22.11, 22.53, 22.51, 22.48, 22.42, 22.37, 22.29, 22.22, 22.19, 22.18, 22.42,
        22.68, 22.94, 23.08, 23.02, 22.94, 22.87, 22.95, 22.99, 23.01, 22.93, 22.81, 22.66, 18.69,
        19.03, 23.44, 23.32, 21.24, 21.16,
    ];

    #[test]
    fn level_speeds_without_a_plateau_give_their_median() {
        let own = SetSpeeds::default();
        let mut e = SpeedEstimates::new(own);
        for (k, v) in LACC_LEVEL_SPEEDS.into_iter().enumerate() {
            e.add_level(v);
            if k + 1 < 30 {
                assert_eq!(e.set_speeds().v_cc, own.v_cc, "after {} samples", k + 1);
            }
        }
        assert_eq!(e.level.total(), 31.0);
        // Their mode is near 23.0 m/s, 0.8 above the set speed; too few samples are near it.
        let mode = e.level.kernel_mode(MODE_STD, 0);
        assert!((mode - 23.0).abs() < 0.15, "{mode}");
        // The median's bin [22.50, 22.55), by its centre.
        let v_cc = e.set_speeds().v_cc;
        assert!((v_cc - 22.525).abs() < 1e-9, "{v_cc}");
    }

    #[test]
    fn a_cruise_plateau_becomes_the_cruise_speed() {
        // A leader cruising at 88 km/h after the transients above (none near it): 30 samples
        // with the radar's noise (a fixed +-0.125 m/s pattern) make its plateau.
        let own = SetSpeeds::default();
        let mut e = SpeedEstimates::new(own);
        for v in LACC_LEVEL_SPEEDS {
            e.add_level(v);
        }
        let cruise = 88.0 / 3.6;
        for k in 0..29 {
            e.add_level(cruise + [0.125, -0.125, 0.0][k % 3]);
            // Until then the median, still among the transients' speeds.
            let v_cc = e.set_speeds().v_cc;
            assert!(v_cc < 23.5, "after {} samples: {v_cc}", k + 1);
        }
        e.add_level(cruise);
        let v_cc = e.set_speeds().v_cc;
        assert!((v_cc - cruise).abs() < 0.05, "{v_cc} vs {cruise}");
    }
}
