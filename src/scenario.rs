//! Scenario files: serde TOML describing the road, the two trucks and their controllers, the sensors
//! and the clock. Unknown fields and invalid values give an error naming the field (and, for
//! syntax and type errors, the line).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use crate::control::{ControllerKind, SetSpeeds};
use crate::road::{Road, RoadError};
use crate::sensor::SensorConfig;
use crate::sim::Clock;
use crate::vehicle::{presets, TruckParams};

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: field `{field}`: {message}")]
    Invalid {
        file: PathBuf,
        field: String,
        message: String,
    },
    #[error(transparent)]
    Road(#[from] RoadError),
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
}

impl Default for SimSection {
    fn default() -> Self {
        SimSection {
            dt_s: 0.1,
            control_dt_s: 1.0,
            duration_s: None,
            distance_m: None,
            seed: 1,
            leader_log_dt_s: 1.0,
        }
    }
}

/// A truck: preset plus optional overrides (the fields shared by `[leader]` and `[follower]`).
#[derive(Debug, Clone)]
pub struct TruckSection {
    pub preset: String,
    pub mass_kg: Option<f64>,
    pub cd_a_m2: Option<f64>,
}

macro_rules! truck_section {
    ($t:ty) => {
        impl $t {
            pub fn truck(&self) -> TruckSection {
                TruckSection {
                    preset: self.preset.clone(),
                    mass_kg: self.mass_kg,
                    cd_a_m2: self.cd_a_m2,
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
    pub controller: ControllerKind,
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
    24.0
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
    #[serde(default = "default_follower")]
    pub controller: FollowerKind,
    #[serde(default = "default_gap")]
    pub desired_gap_m: f64,
    /// Initial gap [m] (default: the desired gap).
    pub initial_gap_m: Option<f64>,
    /// Predictor used by the MPC follower.
    #[serde(default = "default_predictor")]
    pub predictor: String,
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
}

impl Default for CompareSection {
    fn default() -> Self {
        CompareSection {
            train_until_s: 1200.0,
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
    /// MPC settings, parsed by the MPC module (kept as a table here so this module does not depend on it).
    #[serde(default)]
    pub mpc: toml::Table,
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
}

impl Scenario {
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses scenario text; relative paths are resolved against `path`'s directory.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let invalid = |field: &str, message: String| ScenarioError::Invalid {
            file: path.to_path_buf(),
            field: field.into(),
            message,
        };
        let base = path.parent().unwrap_or(Path::new("."));
        let road_file = base.join(&raw.road);
        let road = Road::from_csv(&road_file)?;

        let positive = |field: &str, v: f64| -> Result<(), ScenarioError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    field,
                    format!("must be a positive number, got {v}"),
                ))
            }
        };
        positive("sim.dt_s", raw.sim.dt_s)?;
        positive("sim.control_dt_s", raw.sim.control_dt_s)?;
        positive("sim.leader_log_dt_s", raw.sim.leader_log_dt_s)?;
        if raw.sim.control_dt_s + 1e-12 < raw.sim.dt_s {
            return Err(invalid("sim.control_dt_s", "must be >= sim.dt_s".into()));
        }
        if let Some(d) = raw.sim.duration_s {
            positive("sim.duration_s", d)?;
        }
        if let Some(d) = raw.sim.distance_m {
            positive("sim.distance_m", d)?;
        }
        positive("leader.v_cc_kmh", raw.leader.v_cc_kmh)?;
        if raw.leader.v_dhsc_kmh < raw.leader.v_cc_kmh {
            return Err(invalid(
                "leader.v_dhsc_kmh",
                format!("must be >= leader.v_cc_kmh ({})", raw.leader.v_cc_kmh),
            ));
        }
        positive("follower.desired_gap_m", raw.follower.desired_gap_m)?;
        let train = raw.compare.train_until_s;
        if !(train.is_finite() && train >= 0.0) {
            return Err(invalid(
                "compare.train_until_s",
                format!("must be a number >= 0, got {train}"),
            ));
        }
        if let Some(g) = raw.follower.initial_gap_m {
            positive("follower.initial_gap_m", g)?;
        }
        raw.sensor
            .validate()
            .map_err(|m| invalid(m.split(' ').next().unwrap_or("sensor"), m.clone()))?;
        let leader_params = truck_params(&raw.leader.truck(), "leader", &invalid)?;
        let follower_params = truck_params(&raw.follower.truck(), "follower", &invalid)?;

        let speeds = SetSpeeds {
            v_cc: raw.leader.v_cc_kmh / 3.6,
            v_dhsc: raw.leader.v_dhsc_kmh / 3.6,
        };
        let distance_m = raw.sim.distance_m.unwrap_or(
            road.end()
                - road.start()
                - raw
                    .follower
                    .initial_gap_m
                    .unwrap_or(raw.follower.desired_gap_m),
        );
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
            raw,
        })
    }

    pub fn leader_v0(&self) -> f64 {
        self.raw
            .leader
            .v0_kmh
            .map(|v| v / 3.6)
            .unwrap_or(self.speeds.v_cc)
    }

    pub fn initial_gap(&self) -> f64 {
        self.raw
            .follower
            .initial_gap_m
            .unwrap_or(self.raw.follower.desired_gap_m)
    }
}

fn truck_params(
    t: &TruckSection,
    who: &str,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
) -> Result<TruckParams, ScenarioError> {
    let mut p = presets::by_name(&t.preset).ok_or_else(|| {
        invalid(
            &format!("{who}.preset"),
            format!(
                "unknown preset `{}` (known: {})",
                t.preset,
                presets::PRESET_NAMES.join(", ")
            ),
        )
    })?;
    if let Some(m) = t.mass_kg {
        if !(m.is_finite() && (1000.0..=100_000.0).contains(&m)) {
            return Err(invalid(
                &format!("{who}.mass_kg"),
                format!("{m} is outside 1000..100000 kg"),
            ));
        }
        p.mass_kg = m;
    }
    if let Some(c) = t.cd_a_m2 {
        if !(c.is_finite() && c > 0.0 && c < 30.0) {
            return Err(invalid(
                &format!("{who}.cd_a_m2"),
                format!("{c} is outside 0..30 m^2"),
            ));
        }
        p.cd_a_m2 = c;
    }
    Ok(p)
}
