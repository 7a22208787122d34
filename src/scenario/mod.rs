//! Scenario files: serde TOML describing the road, the two trucks and their controllers, the sensors,
//! the MPC and the clock. Unknown fields and invalid values give an error naming the file and the
//! field (and, for syntax and type errors, the line). Everything derived from the file (truck
//! parameters, set speeds, clock, MPC settings) is computed in one place, [`Scenario::from_file`],
//! so an edited copy ([`Scenario::with_file`]) cannot keep a stale derived value. How a scenario
//! becomes runs (leader, follower, predictor, MPC) is in [`build`].

pub mod build;

use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use crate::check::{self, FieldError};
use crate::control::{LeaderModel, LeaderTuning, SetSpeeds};
use crate::evaluate::LeaderLog;
use crate::mpc::MpcConfig;
use crate::predict;
use crate::road::{Road, RoadError};
use crate::sensor::SensorConfig;
use crate::sim::Clock;
use crate::units::kmh;
use crate::vehicle::{presets, TruckParams};

use crate::limits::{CD_A_M2, DESIRED_GAP_M, MASS_KG, MU, SET_SPEED_KMH};
/// A file shipped with the project (`rel` from the repository root) as an absolute path: the
/// commands' default scenarios and roads, so they run from any directory.
pub fn bundled(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Longest traction interruption of a shift accepted [s] (AMTs take 0.5-1.5 s).
const SHIFT_S: f64 = 5.0;

#[derive(Debug, Error)]
pub enum ScenarioError {
    // `error`, not `source`: the message already says it, and a source would print it twice.
    #[error("{file}: cannot read: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: field `{field}`: {message}")]
    Invalid {
        file: PathBuf,
        field: String,
        message: String,
    },
    #[error("{file}: road `{road}`: {error}")]
    Road {
        file: PathBuf,
        road: PathBuf,
        error: RoadError,
    },
}

/// `[sim]`: clock, stopping rule and seed.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    /// Integration step [s].
    pub dt_s: f64,
    /// Follower control step [s].
    pub control_dt_s: f64,
    /// Stop after this time [s] (default: no limit but the distance).
    pub duration_s: Option<f64>,
    /// Stop when the leader has driven this far [m] (default: to the end of the road).
    pub distance_m: Option<f64>,
    pub seed: u64,
    /// Sample period of leader_log.csv [s].
    pub leader_log_dt_s: f64,
    /// Gap-dependent air drag (`crate::vehicle::drafting`) of the follower, and of the leader with
    /// the follower behind it (its reported fuel, `crate::sim`); false reproduces the thesis'
    /// constant drag.
    pub drafting: bool,
    /// Tyre-road friction of both trucks (`crate::limits::MU`): braking is capped at `mu m g`
    /// in the plants and in what the followers plan with.
    pub mu: f64,
    /// What happens at the end of the road profile: `stop` (default; a `distance_m` beyond the
    /// road is refused) or `repeat` (the profile is driven again from its start, as often as
    /// `distance_m` or `duration_s` needs, see [`Road::repeated`]).
    pub past_road_end: PastRoadEnd,
}

/// See [`SimSection::past_road_end`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PastRoadEnd {
    #[default]
    Stop,
    Repeat,
}

/// Road beyond the leader's stopping point that a repeated road keeps for the previews of the
/// predictors and the MPC (150 s at up to 30 m/s, with margin) [m].
const REPEAT_PREVIEW_M: f64 = 10_000.0;

impl Default for SimSection {
    fn default() -> Self {
        SimSection {
            dt_s: 0.1,
            control_dt_s: 1.0,
            duration_s: None,
            distance_m: None,
            seed: 1,
            leader_log_dt_s: 1.0,
            drafting: true,
            mu: crate::vehicle::DRY_ASPHALT_MU,
            past_road_end: PastRoadEnd::Stop,
        }
    }
}

/// A truck: preset plus optional overrides (the fields shared by `[leader]` and `[follower]`).
#[derive(Debug, Clone)]
pub struct TruckSection {
    pub preset: String,
    pub mass_kg: Option<f64>,
    pub cd_a_m2: Option<f64>,
    pub shift_interruption_s: Option<f64>,
}

macro_rules! truck_section {
    ($t:ty) => {
        impl $t {
            pub fn truck(&self) -> TruckSection {
                TruckSection {
                    preset: self.preset.clone(),
                    mass_kg: self.mass_kg,
                    cd_a_m2: self.cd_a_m2,
                    shift_interruption_s: self.shift_interruption_s,
                }
            }
        }
    };
}
truck_section!(LeaderSection);
truck_section!(FollowerSection);

fn default_preset() -> String {
    "vecto40t".into()
}

/// `[leader]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSection {
    /// `thesis` or `vecto40t`.
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Override of the vehicle mass [kg].
    pub mass_kg: Option<f64>,
    /// Override of the drag area c_d A [m^2].
    pub cd_a_m2: Option<f64>,
    /// Traction interruption of a gear shift [s] (default: the preset's, off).
    pub shift_interruption_s: Option<f64>,
    /// `cc`, `lacc`, or a zoo design: `pi`, `eco`, `human` (tuned in `[leader.pi]` ...).
    /// Exactly one of `controller` and `log`.
    pub controller: Option<LeaderModel>,
    /// A recorded leader to replay (the `evaluate` log format, 1-10 Hz), relative to the file.
    pub log: Option<PathBuf>,
    #[serde(default)]
    pub pi: crate::control::PiConfig,
    #[serde(default)]
    pub eco: crate::control::EcoConfig,
    #[serde(default)]
    pub human: crate::control::HumanConfig,
    #[serde(default = "default_vcc")]
    pub v_cc_kmh: f64,
    #[serde(default = "default_vdhsc")]
    pub v_dhsc_kmh: f64,
    /// Initial speed [km/h] (default: v_cc).
    pub v0_kmh: Option<f64>,
}

fn default_vcc() -> f64 {
    80.0
}
fn default_vdhsc() -> f64 {
    84.0
}
fn default_gap() -> f64 {
    crate::limits::DEFAULT_DESIRED_GAP_M
}
fn default_predictor() -> String {
    "auto".into()
}

/// The follower's controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FollowerKind {
    /// Simple constant-gap ACC.
    Acc,
    /// Predictor + MPC.
    Mpc,
}

/// `[follower]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerSection {
    /// `thesis` or `vecto40t`.
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Override of the vehicle mass [kg].
    pub mass_kg: Option<f64>,
    /// Override of the drag area c_d A [m^2].
    pub cd_a_m2: Option<f64>,
    /// Traction interruption of a gear shift [s] (default: the preset's, off).
    pub shift_interruption_s: Option<f64>,
    #[serde(default = "default_follower")]
    pub controller: FollowerKind,
    #[serde(default = "default_gap")]
    pub desired_gap_m: f64,
    /// Initial gap [m] (default: the desired gap).
    pub initial_gap_m: Option<f64>,
    /// Predictor used by the MPC follower.
    #[serde(default = "default_predictor")]
    pub predictor: String,
    /// `truck_prior` (default): the follower's predictor also knows a truck made like its own
    /// ([`crate::predict::TruckPrior`]: it answers until the predictor is trained and is one
    /// more candidate of the ensembles); `constant`: constant speed until trained.
    #[serde(default)]
    pub until_trained: crate::predict::prior_fallback::UntrainedFallback,
}

fn default_follower() -> FollowerKind {
    FollowerKind::Mpc
}

/// `[compare]`: the protocol of `leadpredict compare` (and `sweep`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompareSection {
    /// Every mode drives with constant-speed predictions until this time while the predictor
    /// trains on what the follower observes; the modes differ only after it (thesis 5.3.9: the
    /// predictor is tested from a trained state; 0 lets the predictor drive from the start) [s].
    pub train_until_s: f64,
    /// How far ahead perfect information knows the leader [s]; beyond it the leader is taken to
    /// hold the speed it has there (none: the whole horizon). An oracle of a given reach: the
    /// saving it keeps tells how far ahead a predictor must be right for the fuel.
    pub perfect_reach_s: Option<f64>,
}

impl Default for CompareSection {
    fn default() -> Self {
        CompareSection {
            train_until_s: 1200.0,
            perfect_reach_s: None,
        }
    }
}

/// The raw file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Human-readable name.
    pub name: Option<String>,
    /// Road profile CSV, relative to the scenario file.
    pub road: PathBuf,
    #[serde(default)]
    pub sim: SimSection,
    pub leader: LeaderSection,
    pub follower: FollowerSection,
    #[serde(default)]
    pub sensor: SensorConfig,
    #[serde(default)]
    pub compare: CompareSection,
    /// MPC settings (`desired_gap_m` comes from `[follower]`).
    #[serde(default)]
    pub mpc: MpcConfig,
}

/// A loaded, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub file: PathBuf,
    pub road_file: PathBuf,
    pub road: Road,
    pub raw: ScenarioFile,
    pub leader_params: TruckParams,
    pub follower_params: TruckParams,
    pub speeds: SetSpeeds,
    pub clock: Clock,
    /// `[mpc]` with the follower's desired gap, validated.
    pub mpc: MpcConfig,
    /// The recorded leader of `[leader] log`, checked for replay.
    pub leader_log: Option<LeaderLog>,
}

impl Scenario {
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path)
    }

    /// Parses scenario text; relative paths are resolved against `path`'s directory.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let parse_error = |message: String| ScenarioError::Parse {
            file: path.to_path_buf(),
            message,
        };
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
        // The gap is the follower's, one value for every controller: refuse a second one.
        let table: toml::Table = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
        if table
            .get("mpc")
            .and_then(|m| m.get("desired_gap_m"))
            .is_some()
        {
            return Err(invalid(
                path,
                FieldError::new("mpc.desired_gap_m", "set [follower] desired_gap_m instead"),
            ));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let road_file = base.join(&raw.road);
        let road = Road::from_csv(&road_file).map_err(|error| ScenarioError::Road {
            file: path.to_path_buf(),
            road: raw.road.clone(),
            error,
        })?;
        Self::from_file(raw, path, road_file, road)
    }

    /// Validates `raw` and derives everything the runs need from it (`road` already loaded from
    /// `road_file`).
    pub fn from_file(
        raw: ScenarioFile,
        path: &Path,
        road_file: PathBuf,
        road: Road,
    ) -> Result<Scenario, ScenarioError> {
        let road = repeat_if_asked(&raw, road);
        validate(&raw, &road).map_err(|e| invalid(path, e))?;
        let mut leader_params =
            truck_params(&raw.leader.truck(), "leader").map_err(|e| invalid(path, e))?;
        let mut follower_params =
            truck_params(&raw.follower.truck(), "follower").map_err(|e| invalid(path, e))?;
        leader_params.mu = raw.sim.mu;
        follower_params.mu = raw.sim.mu;
        let leader_log = match &raw.leader.log {
            Some(log) => {
                let file = path.parent().unwrap_or(Path::new(".")).join(log);
                let log = crate::replay::load(&file)
                    .and_then(|l| l.check_on_road(&road, &file).map(|_| l))
                    .map_err(|e| invalid(path, FieldError::new("leader.log", format!("{e:#}"))))?;
                let behind = log.s[0] - road_gap(&raw);
                // Slack: the first logged position is a noisy radar measurement.
                let start = road.start() - crate::evaluate::POSITION_SLACK_M;
                check::ensure(behind >= start, "leader.log", || {
                    format!(
                        "the follower would start at {behind:.0} m, before the road's start \
                         ({:.0} m): the log starts too close to it",
                        road.start()
                    )
                })
                .map_err(|e| invalid(path, e))?;
                Some(log)
            }
            None => None,
        };
        let mut mpc = raw.mpc.clone();
        mpc.desired_gap_m = raw.follower.desired_gap_m;
        mpc.drafting = raw.sim.drafting.then(crate::vehicle::Drafting::default);
        mpc.validate().map_err(|e| invalid(path, e.within("mpc")))?;
        let speeds = SetSpeeds {
            v_cc: kmh(raw.leader.v_cc_kmh),
            v_dhsc: kmh(raw.leader.v_dhsc_kmh),
        };
        let distance_m = raw.sim.distance_m.unwrap_or(road_distance(&raw, &road));
        let clock = Clock {
            dt: raw.sim.dt_s,
            duration_s: raw.sim.duration_s.unwrap_or(f64::INFINITY).min(
                // Without a duration, allow the distance at half the set speed.
                2.0 * distance_m / speeds.v_cc.max(1.0) + 600.0,
            ),
            distance_m,
        };
        Ok(Scenario {
            name: raw.name.clone().unwrap_or_else(|| {
                path.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            }),
            file: path.to_path_buf(),
            road_file,
            road,
            leader_params,
            follower_params,
            speeds,
            clock,
            mpc,
            leader_log,
            raw,
        })
    }

    /// This scenario with its file contents replaced by `raw` (same road), derived values
    /// computed again and validated again.
    pub fn with_file(&self, raw: ScenarioFile) -> Result<Scenario, ScenarioError> {
        Self::from_file(raw, &self.file, self.road_file.clone(), self.road.clone())
    }

    /// The leader's initial speed (a replayed leader's first logged speed).
    pub fn leader_v0(&self) -> f64 {
        if let Some(log) = &self.leader_log {
            return log.reference()[0];
        }
        self.raw.leader.v0_kmh.map(kmh).unwrap_or(self.speeds.v_cc)
    }

    /// The zoo designs' tuning from `[leader.pi]`, `[leader.eco]`, `[leader.human]`.
    pub fn leader_tuning(&self) -> LeaderTuning {
        LeaderTuning {
            pi: self.raw.leader.pi,
            eco: self.raw.leader.eco,
            human: self.raw.leader.human,
        }
    }

    /// Plausible but odd values, one line each naming the field (print them, do not refuse).
    pub fn warnings(&self) -> Vec<String> {
        let l = &self.raw.leader;
        crate::limits::odd_values(
            &[
                ("leader.v_cc_kmh", l.v_cc_kmh),
                ("leader.v_dhsc_kmh", l.v_dhsc_kmh),
            ],
            self.raw.follower.desired_gap_m,
        )
        .into_iter()
        .map(|(field, message)| {
            let field = if field == "desired_gap_m" {
                "follower.desired_gap_m".to_string()
            } else {
                field
            };
            format!("field `{field}`: {message}")
        })
        .collect()
    }

    /// For `compare` and `sweep`: a run that ends before `[compare] train_until_s` leaves
    /// nothing to compare (the modes drive alike until then).
    pub fn training_warning(&self) -> Option<String> {
        let train = self.raw.compare.train_until_s;
        // The leader at its set speed: the shortest the run can be.
        let run_s = (self.clock.distance_m / self.speeds.v_cc).min(self.clock.duration_s);
        (train > 0.0 && run_s <= train).then(|| {
            format!(
                "field `compare.train_until_s`: the run lasts about {run_s:.0} s ({:.1} km at {:.0} km/h), not longer than the {train:.0} s training period: the modes drive alike throughout and the test savings are undefined",
                self.clock.distance_m / 1000.0,
                self.raw.leader.v_cc_kmh
            )
        })
    }

    pub fn initial_gap(&self) -> f64 {
        self.raw
            .follower
            .initial_gap_m
            .unwrap_or(self.raw.follower.desired_gap_m)
    }
}

fn invalid(file: &Path, e: FieldError) -> ScenarioError {
    ScenarioError::Invalid {
        file: file.to_path_buf(),
        field: e.field,
        message: e.message,
    }
}

/// The distance the leader can drive on the road: from its start (the follower's initial gap
/// ahead of the road's start) to the road's end [m].
fn road_distance(raw: &ScenarioFile, road: &Road) -> f64 {
    road.end() - road.start() - road_gap(raw)
}

/// The road the run needs: with `past_road_end = "repeat"`, copies of the profile until the
/// leader's `distance_m` (or `duration_s` at its DHSC speed, with margin) and the previews
/// beyond it fit; otherwise `road` itself.
fn repeat_if_asked(raw: &ScenarioFile, road: Road) -> Road {
    if raw.sim.past_road_end != PastRoadEnd::Repeat {
        return road;
    }
    let drive = match (raw.sim.distance_m, raw.sim.duration_s) {
        (Some(d), _) => d,
        (None, Some(t)) => 1.2 * t * kmh(raw.leader.v_dhsc_kmh.max(raw.leader.v_cc_kmh)),
        (None, None) => return road,
    };
    // Invalid values are refused by `validate` on the road as it is.
    if !(drive.is_finite() && drive > 0.0) || drive > 1e8 {
        return road;
    }
    road.repeated(drive + road_gap(raw) + REPEAT_PREVIEW_M)
}

/// The follower's initial gap [m].
fn road_gap(raw: &ScenarioFile) -> f64 {
    raw.follower
        .initial_gap_m
        .unwrap_or(raw.follower.desired_gap_m)
}

fn validate(raw: &ScenarioFile, road: &Road) -> Result<(), FieldError> {
    let sim = &raw.sim;
    check::positive("sim.dt_s", sim.dt_s)?;
    check::positive("sim.control_dt_s", sim.control_dt_s)?;
    check::positive("sim.leader_log_dt_s", sim.leader_log_dt_s)?;
    check::ensure(
        sim.control_dt_s + 1e-12 >= sim.dt_s,
        "sim.control_dt_s",
        || format!("must be >= sim.dt_s ({})", sim.dt_s),
    )?;
    check::in_range("sim.mu", sim.mu, MU.0, MU.1)?;
    if let Some(d) = sim.duration_s {
        check::positive("sim.duration_s", d)?;
    }
    let (lo, hi) = SET_SPEED_KMH;
    check::in_range("leader.v_cc_kmh", raw.leader.v_cc_kmh, lo, hi)?;
    check::in_range("leader.v_dhsc_kmh", raw.leader.v_dhsc_kmh, lo, hi)?;
    check::ensure(
        raw.leader.v_dhsc_kmh >= raw.leader.v_cc_kmh,
        "leader.v_dhsc_kmh",
        || format!("must be >= leader.v_cc_kmh ({})", raw.leader.v_cc_kmh),
    )?;
    if let Some(v) = raw.leader.v0_kmh {
        check::in_range("leader.v0_kmh", v, 0.0, hi)?;
    }
    check::ensure(
        raw.leader.controller.is_some() != raw.leader.log.is_some(),
        "leader.controller",
        || {
            "give exactly one of `controller` (a leader to simulate) and `log` (one to replay)"
                .into()
        },
    )?;
    raw.leader
        .pi
        .validate()
        .map_err(|e| e.within("leader.pi"))?;
    raw.leader
        .eco
        .validate()
        .map_err(|e| e.within("leader.eco"))?;
    raw.leader
        .human
        .validate()
        .map_err(|e| e.within("leader.human"))?;
    let (lo, hi) = DESIRED_GAP_M;
    check::in_range("follower.desired_gap_m", raw.follower.desired_gap_m, lo, hi)?;
    if let Some(g) = raw.follower.initial_gap_m {
        check::positive("follower.initial_gap_m", g)?;
    }
    let on_road = road_distance(raw, road);
    check::ensure(on_road > 0.0, "follower.initial_gap_m", || {
        format!(
            "leaves no road ahead of the leader (road {:.0} m)",
            road.length()
        )
    })?;
    if let Some(d) = sim.distance_m {
        check::positive("sim.distance_m", d)?;
        check::ensure(d <= on_road + 1e-6, "sim.distance_m", || {
            format!(
                "{d} m is longer than the road ahead of the leader ({on_road:.0} m); \
                 set [sim] past_road_end = \"repeat\" to drive the profile again"
            )
        })?;
    }
    check::non_negative("compare.train_until_s", raw.compare.train_until_s)?;
    if let Some(reach) = raw.compare.perfect_reach_s {
        check::non_negative("compare.perfect_reach_s", reach)?;
    }
    raw.sensor.validate().map_err(|e| e.within("sensor"))?;
    let name = &raw.follower.predictor;
    check::ensure(
        predict::PREDICTOR_NAMES.contains(&name.as_str()),
        "follower.predictor",
        || {
            format!(
                "unknown predictor `{name}` (known: {})",
                predict::PREDICTOR_NAMES.join(", ")
            )
        },
    )?;
    Ok(())
}

fn truck_params(t: &TruckSection, who: &str) -> Result<TruckParams, FieldError> {
    let mut p = presets::by_name(&t.preset).ok_or_else(|| {
        FieldError::new(
            format!("{who}.preset"),
            format!(
                "unknown preset `{}` (known: {})",
                t.preset,
                presets::PRESET_NAMES.join(", ")
            ),
        )
    })?;
    if let Some(m) = t.mass_kg {
        p.mass_kg = check::in_range(&format!("{who}.mass_kg"), m, MASS_KG.0, MASS_KG.1)?;
    }
    if let Some(c) = t.cd_a_m2 {
        p.cd_a_m2 = check::in_range(&format!("{who}.cd_a_m2"), c, CD_A_M2.0, CD_A_M2.1)?;
    }
    if let Some(x) = t.shift_interruption_s {
        p.shift.interruption_s =
            check::in_range(&format!("{who}.shift_interruption_s"), x, 0.0, SHIFT_S)?;
    }
    Ok(p)
}
