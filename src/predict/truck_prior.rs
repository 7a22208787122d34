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
//! The prior is a guess about a truck nobody described, so it scores its own predictions like
//! the grey box does ([`SelfCheck`]): every 10 s it stores its 150 s prediction and later
//! compares it with what was measured, next to constant speed; while it is the worse of the two
//! it predicts constant speed (`is_trained` false).

use std::collections::VecDeque;

use super::switched_greybox::self_check::SelfCheck;
use super::{ConstantSpeed, Horizon, Observation, Predictor, RoadMap, Trajectory};
use crate::control::SetSpeeds;
use crate::sysid::stats::{self, Histogram, LsLine};
use crate::vehicle::TruckParams;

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
/// Level-road samples needed before their mode replaces the follower's own cruise speed (half
/// a minute at 1 s: the mode's error is then about the radar noise over sqrt(30)).
const MIN_LEVEL_SAMPLES: f64 = 30.0;
/// Histogram bin [m/s] and kernel std [m/s] of the cruise-speed mode: well below the radar's
/// 0.125 m/s noise and about it.
const HIST_BIN: f64 = 0.05;
const MODE_STD: f64 = 0.15;
/// Samples of the local line that takes the radar noise off the current speed (5 s, as the grey
/// box's) and of the smoothed speed whose maximum raises the downhill cap.
const CURRENT_SPEED_SAMPLES: usize = 5;
/// Step of the predictions stored for the self-check [s]: its points are 10 s apart.
const CHECK_DT_S: f64 = 10.0;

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
    fn accelerations(&self, v: f64, alpha: f64) -> (f64, f64) {
        let r = self.params.resistance(v, alpha);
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
fn cc_dhsc_step(forces: &Forces, v: f64, alpha: f64, dt: f64, v_cc: f64, v_cap: f64) -> f64 {
    let (a_full, a_coast) = forces.accelerations(v, alpha);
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
    max_smoothed: f64,
}

impl SpeedEstimates {
    fn new(own: SetSpeeds) -> Self {
        SpeedEstimates {
            own,
            level: Histogram::new(0.0, HIST_BIN, (TABLE_MAX_V * 2.0 / HIST_BIN) as usize),
            max_smoothed: 0.0,
        }
    }

    /// Cruise speed and downhill cap [m/s].
    fn set_speeds(&self) -> (f64, f64) {
        let (v_cc, cap) = if self.level.total() >= MIN_LEVEL_SAMPLES {
            let v_cc = self.level.kernel_mode(MODE_STD, 0);
            (v_cc, v_cc + DHSC_OFFSET_MPS)
        } else {
            (self.own.v_cc, self.own.v_dhsc)
        };
        let cap = cap.max(self.max_smoothed).min(SPEED_LIMITER_MPS);
        (v_cc, cap.max(v_cc))
    }
}

pub struct TruckPrior {
    road: RoadMap,
    forces: Forces,
    recent: VecDeque<Observation>,
    speeds: SpeedEstimates,
    self_check: SelfCheck,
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
            self_check: SelfCheck::default(),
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

    /// The model's prediction, whatever the self-check says.
    fn model_prediction(&self, now: &Observation, horizon: &Horizon) -> Trajectory {
        let (v_cc, v_cap) = self.speeds.set_speeds();
        let n = horizon.points();
        let dt = horizon.dt;
        let mut v = Vec::with_capacity(n);
        let (mut s, mut vk) = (now.s, now.v);
        v.push(vk);
        for _ in 1..n {
            // The grade half a step ahead: the mean over the step's path.
            let alpha = self.road.angle(s + 0.5 * vk * dt);
            let next = cc_dhsc_step(&self.forces, vk, alpha, dt, v_cc, v_cap);
            s += 0.5 * (vk + next) * dt;
            vk = next;
            v.push(vk);
        }
        Trajectory::from_speeds(now.t, now.s, dt, v)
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
            self.speeds.level.add(obs.v);
        }
        let Some(now) = self.current() else { return };
        if self.recent.len() == CURRENT_SPEED_SAMPLES {
            // The mean, not the line's end: at a crest or at the downhill cap the line
            // overshoots, and a cap raised to 24 m/s by it had the follower expect a leader
            // held at 23.3 m/s to pull away (hilly20 seed 1, 200-240 s).
            let mean = self.recent.iter().map(|o| o.v).sum::<f64>() / self.recent.len() as f64;
            self.speeds.max_smoothed = self.speeds.max_smoothed.max(mean);
        }
        self.self_check.score(obs);
        if self.self_check.due(now.t) {
            let h = Horizon {
                length_s: SelfCheck::HORIZON_S,
                dt: CHECK_DT_S,
            };
            let p = self.model_prediction(&now, &h);
            self.self_check.store(now.t, Some(p));
        }
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        let Some(now) = self.current() else {
            return Trajectory::default();
        };
        if self.is_trained() {
            self.model_prediction(&now, horizon)
        } else {
            ConstantSpeed::from_observation(self.recent.back().expect("current exists"), horizon)
        }
    }

    /// Trusted from the first sample until its own checked errors exceed constant speed's.
    fn is_trained(&self) -> bool {
        self.self_check.validation().trusts_model()
    }

    /// Counted in samples of about 1 s (the level-road histogram, the 5-sample speed line).
    fn sample_period_s(&self) -> Option<f64> {
        Some(1.0)
    }

    fn reset(&mut self) {
        self.recent.clear();
        self.speeds = SpeedEstimates::new(self.speeds.own);
        self.self_check = SelfCheck::default();
    }
}
