//! Scenario configuration (TOML): which SUMO vehicle types leadpredict drives and how.
//!
//! ```toml
//! sumocfg = "hilly20.sumocfg"      # relative to this file
//! truck = "vecto40t"               # leadpredict::vehicle::presets name of every controlled truck
//! sumo_driven = ["car"]            # vTypes SUMO drives on purpose (others not in [types] warn)
//! [trucks.truck_follower]          # optional, per controlled type: preset and mass
//! preset = "vecto40t"
//! mass_kg = 60000
//! [types.truck_lead_cc]
//! controller = "cc"                # cc | lacc (target trucks), acc | mpc (followers)
//! v_cc_kmh = 80
//! [types.truck_follower]
//! controller = "mpc"
//! predictor = "auto"               # config::predictor_names(); "constant" is the baseline
//! [types.truck_follower.mpc]       # leadpredict::mpc::MpcConfig fields
//! desired_gap_m = 24
//! solve_latency_s = 0.5            # optional: QP solves run while SUMO steps (a whole number of
//!                                  # control periods; costs some fuel, scenarios/sumo/README.md)
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use std::sync::Arc;

use leadpredict::check::{self, FieldError};
use leadpredict::control::SetSpeeds;
use leadpredict::follow::time_gap_acc::DEFAULT_STANDSTILL_GAP_M;
use leadpredict::limits::{
    odd_values, DEFAULT_DESIRED_GAP_M, DESIRED_GAP_M, MASS_KG, SET_SPEED_KMH,
};
use leadpredict::mpc::MpcConfig;
use leadpredict::predict::prior_fallback::UntrainedFallback;
use leadpredict::predict::{self, Predictor};
use leadpredict::road::Road;
use leadpredict::sensor::SensorConfig;
use leadpredict::units;
use leadpredict::vehicle::{presets, TruckParams};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::overtake::Overtake;
use crate::solve_phase::SolvePhases;

#[derive(Debug, Error)]
pub enum ConfigError {
    // `error`, not `source`: the message already says it, and a source would print it twice.
    #[error("{file}: cannot read: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}: {message}")]
    Invalid { file: PathBuf, message: String },
    #[error("{file}: {error}")]
    Field { file: PathBuf, error: FieldError },
}

/// Masses of the TOML and of the route file closer than this agree [kg] (rounding).
const MASS_AGREEMENT_KG: f64 = 0.5;

/// How far from a whole number of control periods a solve latency may be (float division).
const WHOLE_PERIODS_TOL: f64 = 1e-6;

fn default_drafting() -> bool {
    true
}
fn default_truck() -> String {
    "vecto40t".into()
}
fn default_radar_range() -> f64 {
    250.0
}
fn default_control_period() -> f64 {
    0.1
}
fn default_v_cc() -> f64 {
    80.0
}
fn default_v_dhsc() -> f64 {
    84.0
}
fn default_time_gap() -> f64 {
    2.0
}
fn default_standstill() -> f64 {
    DEFAULT_STANDSTILL_GAP_M
}
fn default_acc_time_gap() -> f64 {
    1.8
}

/// Predictor names a follower's `predictor` field accepts (`leadpredict::predict::make`'s).
pub fn predictor_names() -> Vec<&'static str> {
    predict::PREDICTOR_NAMES.to_vec()
}

/// Builds a follower's leader predictor by name (see [`predictor_names`]).
pub fn make_predictor(name: &str, road: Arc<Road>) -> Result<Box<dyn Predictor>, String> {
    predict::make(name, road)
}

/// The controller of one vehicle type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "controller", rename_all = "lowercase", deny_unknown_fields)]
pub enum TypeControl {
    /// Cruise control with downhill speed control; an ACC gap law takes over behind slower traffic.
    Cc {
        #[serde(default = "default_v_cc")]
        v_cc_kmh: f64,
        #[serde(default = "default_v_dhsc")]
        v_dhsc_kmh: f64,
        /// Time gap of the ACC that keeps the truck behind slower vehicles [s].
        #[serde(default = "default_acc_time_gap")]
        acc_time_gap_s: f64,
    },
    /// Look-ahead cruise control (same fields as `cc`).
    Lacc {
        #[serde(default = "default_v_cc")]
        v_cc_kmh: f64,
        #[serde(default = "default_v_dhsc")]
        v_dhsc_kmh: f64,
        #[serde(default = "default_acc_time_gap")]
        acc_time_gap_s: f64,
    },
    /// The gap-law ACC follower (leadpredict::follow::GapAcc) with a time-gap spacing policy.
    Acc {
        #[serde(default = "default_time_gap")]
        time_gap_s: f64,
        #[serde(default = "default_standstill")]
        standstill_gap_m: f64,
        #[serde(default = "default_v_cc")]
        free_speed_kmh: f64,
        /// Downhill speed limit: above it the follower brakes even to close a gap.
        #[serde(default = "default_v_dhsc")]
        max_speed_kmh: f64,
    },
    /// The predictor + MPC follower (leadpredict::mpc); `mpc` holds its settings.
    /// Without a vehicle ahead in radar range the truck cruises at `free_speed_kmh` (CC with
    /// downhill speed control at `max_speed_kmh`).
    Mpc {
        /// A name from [`predictor_names`] (`constant` is the baseline).
        predictor: String,
        /// The predictor for a radar target that is itself an MPC follower (a platoon member
        /// behind another; the plugin knows who drives whom). Default: `predictor`.
        #[serde(default)]
        predictor_behind_mpc: Option<String>,
        /// What the predictors answer until trained: `constant` or `truck_prior` (a truck
        /// made like this one under CC + DHSC or under our LACC, also a candidate of `auto`'s
        /// mix; `leadpredict::predict::truck_prior`).
        #[serde(default)]
        until_trained: UntrainedFallback,
        #[serde(default = "default_v_cc")]
        free_speed_kmh: f64,
        #[serde(default = "default_v_dhsc")]
        max_speed_kmh: f64,
        #[serde(default)]
        mpc: Box<MpcConfig>,
    },
}

impl TypeControl {
    pub fn name(&self) -> &'static str {
        match self {
            TypeControl::Cc { .. } => "cc",
            TypeControl::Lacc { .. } => "lacc",
            TypeControl::Acc { .. } => "acc",
            TypeControl::Mpc { .. } => "mpc",
        }
    }

    pub fn is_follower(&self) -> bool {
        matches!(self, TypeControl::Acc { .. } | TypeControl::Mpc { .. })
    }

    pub fn set_speeds(&self) -> Option<SetSpeeds> {
        match self {
            TypeControl::Cc { .. } | TypeControl::Lacc { .. } => {
                let [(_, v_cc_kmh), (_, v_dhsc_kmh)] = self.speeds_kmh();
                Some(SetSpeeds {
                    v_cc: units::kmh(v_cc_kmh),
                    v_dhsc: units::kmh(v_dhsc_kmh),
                })
            }
            _ => None,
        }
    }

    /// The set speed and the speed limit above it, `(field, km/h)`, as spelled in the file.
    fn speeds_kmh(&self) -> [(&'static str, f64); 2] {
        match *self {
            TypeControl::Cc {
                v_cc_kmh,
                v_dhsc_kmh,
                ..
            }
            | TypeControl::Lacc {
                v_cc_kmh,
                v_dhsc_kmh,
                ..
            } => [("v_cc_kmh", v_cc_kmh), ("v_dhsc_kmh", v_dhsc_kmh)],
            TypeControl::Acc {
                free_speed_kmh,
                max_speed_kmh,
                ..
            }
            | TypeControl::Mpc {
                free_speed_kmh,
                max_speed_kmh,
                ..
            } => [
                ("free_speed_kmh", free_speed_kmh),
                ("max_speed_kmh", max_speed_kmh),
            ],
        }
    }

    /// Checks ranges; the error names the field as it is spelled in the file.
    fn validate(&self) -> Result<(), FieldError> {
        let [set, limit] = self.speeds_kmh();
        speed_limit_above_set_speed(set, limit)?;
        match *self {
            TypeControl::Cc { acc_time_gap_s, .. } | TypeControl::Lacc { acc_time_gap_s, .. } => {
                check::positive("acc_time_gap_s", acc_time_gap_s)?;
            }
            TypeControl::Acc {
                time_gap_s,
                standstill_gap_m,
                ..
            } => {
                check::positive("time_gap_s", time_gap_s)?;
                check::in_range(
                    "standstill_gap_m",
                    standstill_gap_m,
                    DESIRED_GAP_M.0,
                    DESIRED_GAP_M.1,
                )?;
            }
            TypeControl::Mpc {
                ref predictor,
                ref predictor_behind_mpc,
                ref mpc,
                ..
            } => {
                let fields = std::iter::once(("predictor", predictor)).chain(
                    predictor_behind_mpc
                        .iter()
                        .map(|p| ("predictor_behind_mpc", p)),
                );
                for (field, name) in fields {
                    check::ensure(predictor_names().contains(&name.as_str()), field, || {
                        format!(
                            "{name:?} is not known; valid names: {}",
                            predictor_names().join(", ")
                        )
                    })?;
                }
                mpc.validate().map_err(|e| e.within("mpc"))?;
                // The same gap limits as scenario files and the FMU (MpcConfig checks the safe
                // gap's fraction of it).
                check::in_range(
                    "mpc.desired_gap_m",
                    mpc.desired_gap_m,
                    DESIRED_GAP_M.0,
                    DESIRED_GAP_M.1,
                )?;
            }
        }
        Ok(())
    }

    /// Plausible but odd values `(field, message)` (leadpredict::limits::odd_values).
    fn odd_values(&self) -> Vec<(String, String)> {
        let gap = match self {
            TypeControl::Mpc { mpc, .. } => mpc.desired_gap_m,
            _ => DEFAULT_DESIRED_GAP_M,
        };
        odd_values(&self.speeds_kmh(), gap)
            .into_iter()
            .map(|(field, message)| match field.as_str() {
                "desired_gap_m" => ("mpc.desired_gap_m".to_string(), message),
                _ => (field, message),
            })
            .collect()
    }
}

/// A set speed and the speed limit above it, each `(field, km/h)`, within the set speeds
/// every entry point accepts (leadpredict::limits::SET_SPEED_KMH).
fn speed_limit_above_set_speed(
    (set_name, set_kmh): (&str, f64),
    (limit_name, limit_kmh): (&str, f64),
) -> Result<(), FieldError> {
    let (lo, hi) = SET_SPEED_KMH;
    check::in_range(set_name, set_kmh, lo, hi)?;
    check::in_range(limit_name, limit_kmh, lo, hi)?;
    check::ensure(limit_kmh >= set_kmh, limit_name, || {
        format!("must not be below {set_name} = {set_kmh}, got {limit_kmh}")
    })
}

/// `error` of the vehicle type `id`, its field spelled `[types.ID] field`.
fn in_type(id: &str, error: FieldError) -> FieldError {
    FieldError::new(format!("[types.{id}] {}", error.field), error.message)
}

/// The truck of one controlled vType, replacing the file's `truck` preset (mixed-mass platoons).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruckChoice {
    /// A leadpredict::vehicle::presets name (default: the file's `truck`).
    #[serde(default)]
    pub preset: Option<String>,
    /// Replaces the preset's mass [kg] (leadpredict::limits::MASS_KG).
    #[serde(default)]
    pub mass_kg: Option<f64>,
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The SUMO configuration, relative to the scenario file.
    pub sumocfg: PathBuf,
    /// Truck preset of every controlled truck.
    #[serde(default = "default_truck")]
    pub truck: String,
    /// Period of the controllers [s]; the truck model is integrated every SUMO step in between.
    #[serde(default = "default_control_period")]
    pub control_period_s: f64,
    /// How far ahead SUMO is asked for a leader [m].
    #[serde(default = "default_radar_range")]
    pub radar_range_m: f64,
    #[serde(default)]
    pub seed: u64,
    /// Stop after this simulated time [s] (default: the .sumocfg's end).
    #[serde(default)]
    pub end_s: Option<f64>,
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Extra SUMO command-line options.
    #[serde(default)]
    pub sumo_args: Vec<String>,
    /// Gap-dependent drag of the controlled trucks (leadpredict::vehicle::drafting) from SUMO's
    /// real leader and follower gaps, also in the MPC's prediction model; false: constant drag.
    #[serde(default = "default_drafting")]
    pub drafting: bool,
    /// How the MPC followers' regular QP solves are put on the control steps of a solve
    /// interval: `round_robin` (default), `off` or `random` (crate::solve_phase).
    #[serde(default)]
    pub solve_phases: SolvePhases,
    /// Controlled vehicle types by SUMO vType id.
    pub types: BTreeMap<String, TypeControl>,
    /// Per controlled type: its truck preset and mass (default: `truck` and the preset's mass).
    #[serde(default)]
    pub trucks: BTreeMap<String, TruckChoice>,
    /// vTypes SUMO drives on purpose; a vType of the simulation in neither list is warned about.
    #[serde(default)]
    pub sumo_driven: Vec<String>,
    /// Which controlled types change lanes (crate::overtake): `true`, `false` or a list.
    #[serde(default)]
    pub overtake: Overtake,
    /// MPC followers bound their predictions by the vehicle ahead of their radar target while
    /// the target follows it (leadpredict::predict::following).
    #[serde(default)]
    pub target_following: bool,
    /// Where the file was read from (resolves `sumocfg`).
    #[serde(skip)]
    pub source: PathBuf,
}

impl Config {
    pub fn from_file(path: impl AsRef<Path>) -> Result<Config, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path)
    }

    /// Parses TOML text; `file` names the source in errors and resolves relative paths.
    pub fn parse(text: &str, file: &Path) -> Result<Config, ConfigError> {
        let invalid = |message: String| ConfigError::Invalid {
            file: file.to_path_buf(),
            message,
        };
        let mut cfg: Config = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        cfg.source = file.to_path_buf();
        if presets::by_name(&cfg.truck).is_none() {
            return Err(invalid(format!(
                "truck = {:?} is not a preset (known: {})",
                cfg.truck,
                presets::PRESET_NAMES.join(", ")
            )));
        }
        let field = |error: FieldError| ConfigError::Field {
            file: file.to_path_buf(),
            error,
        };
        check::positive("control_period_s", cfg.control_period_s).map_err(field)?;
        check::positive("radar_range_m", cfg.radar_range_m).map_err(field)?;
        cfg.sensor
            .validate()
            .map_err(|e| field(e.within("sensor")))?;
        if cfg.types.is_empty() {
            return Err(invalid(
                "[types] lists no controlled vehicle type".to_string(),
            ));
        }
        for (id, choice) in &cfg.trucks {
            let at = |name: &str, message: String| {
                let name = if name.is_empty() {
                    String::new()
                } else {
                    format!(" {name}")
                };
                field(FieldError::new(format!("[trucks.{id}]{name}"), message))
            };
            if !cfg.types.contains_key(id) {
                return Err(at(
                    "",
                    format!("`{id}` is not a controlled type (no [types.{id}])"),
                ));
            }
            if let Some(preset) = &choice.preset {
                if presets::by_name(preset).is_none() {
                    return Err(at(
                        "preset",
                        format!(
                            "{preset:?} is not a preset (known: {})",
                            presets::PRESET_NAMES.join(", ")
                        ),
                    ));
                }
            }
            if let Some(m) = choice.mass_kg {
                check::in_range("mass_kg", m, MASS_KG.0, MASS_KG.1)
                    .map_err(|e| at("mass_kg", e.message))?;
            }
        }
        let controlled: Vec<&str> = cfg.types.keys().map(String::as_str).collect();
        if let Some(bad) = cfg.overtake.unknown(&controlled).first() {
            return Err(invalid(format!(
                "overtake lists `{bad}`, which is not a controlled type (controlled: {})",
                controlled.join(", ")
            )));
        }
        for (id, control) in &cfg.types {
            control.validate().map_err(|e| field(in_type(id, e)))?;
            if let TypeControl::Mpc { mpc, .. } = control {
                // A plan is adopted at a control step: a latency between steps would start the
                // plan later than the state it was predicted for.
                let steps = mpc.solve_latency_s / cfg.control_period_s;
                check::ensure(
                    (steps - steps.round()).abs() <= WHOLE_PERIODS_TOL,
                    &format!("[types.{id}] mpc.solve_latency_s"),
                    || {
                        format!(
                            "must be a whole number of control periods (control_period_s = {}), got {}",
                            cfg.control_period_s, mpc.solve_latency_s
                        )
                    },
                )
                .map_err(field)?;
            }
        }
        Ok(cfg)
    }

    /// The truck model of controlled type `vtype`: its `[trucks]` preset (else `truck`) and
    /// mass (else the vType's `mass` in the route files, `route_masses`, else the preset's).
    pub fn truck_params(&self, vtype: &str, route_masses: &BTreeMap<String, f64>) -> TruckParams {
        let choice = self.trucks.get(vtype);
        let preset = choice
            .and_then(|c| c.preset.as_deref())
            .unwrap_or(&self.truck);
        let mut params = presets::by_name(preset).expect("validated preset");
        if let Some(m) = choice
            .and_then(|c| c.mass_kg)
            .or_else(|| route_masses.get(vtype).copied())
        {
            params.mass_kg = m;
        }
        params
    }

    /// The `mass` of the controlled vTypes in the .sumocfg's route files, checked against the
    /// limits and against `[trucks.TYPE] mass_kg`: a disagreement is refused, since SUMO's
    /// emission cross-check would weigh the truck differently from the model.
    pub fn route_masses(&self) -> Result<BTreeMap<String, f64>, ConfigError> {
        let invalid = |message: String| ConfigError::Invalid {
            file: self.source.clone(),
            message,
        };
        let sumocfg = self.sumocfg_path();
        let Ok(text) = std::fs::read_to_string(&sumocfg) else {
            return Ok(BTreeMap::new()); // SUMO names a missing .sumocfg itself
        };
        let mut out = BTreeMap::new();
        for file in crate::sumo_files::route_files(&text, &sumocfg) {
            let Ok(routes) = std::fs::read_to_string(&file) else {
                continue; // likewise a missing route file
            };
            let masses = crate::sumo_files::vtype_masses(&routes)
                .map_err(|e| invalid(format!("{}: {e}", file.display())))?;
            for (id, kg) in masses
                .into_iter()
                .filter(|(id, _)| self.types.contains_key(id))
            {
                check::in_range("mass", kg, MASS_KG.0, MASS_KG.1).map_err(|e| {
                    invalid(format!("{}: vType `{id}`: {}", file.display(), e.message))
                })?;
                if let Some(own) = self.trucks.get(&id).and_then(|c| c.mass_kg) {
                    if (own - kg).abs() > MASS_AGREEMENT_KG {
                        return Err(invalid(format!(
                            "[trucks.{id}] mass_kg = {own} disagrees with vType `{id}` mass=\"{kg}\" \
                             in {}: set one of them (SUMO's emissions use the vType's)",
                            file.display()
                        )));
                    }
                }
                out.insert(id, kg);
            }
        }
        Ok(out)
    }

    /// Plausible but odd values, one line each naming the file, type and field.
    pub fn warnings(&self) -> Vec<String> {
        self.types
            .iter()
            .flat_map(|(id, control)| {
                control
                    .odd_values()
                    .into_iter()
                    .map(move |(field, message)| {
                        format!("{}: [types.{id}] {field}: {message}", self.source.display())
                    })
            })
            .collect()
    }

    /// Warnings for the vTypes of the simulation (`known`) that are neither controlled nor listed
    /// in `sumo_driven` (SUMO's built-in `DEFAULT_*` types aside): SUMO drives them, perhaps
    /// against the intent (a truck type missing from the file).
    pub fn unlisted_type_warnings(&self, known: &[String]) -> Vec<String> {
        known
            .iter()
            .filter(|t| !t.starts_with("DEFAULT_"))
            .filter(|t| !self.types.contains_key(*t) && !self.sumo_driven.contains(t))
            .map(|t| {
                format!(
                    "{}: vType `{t}` of {} is neither in [types] nor in sumo_driven: SUMO drives it",
                    self.source.display(),
                    self.sumocfg_path().display()
                )
            })
            .collect()
    }

    /// The simulated time the run stops at: `end_s`, else the .sumocfg's `<end value=..>`
    /// (libsumo does not stop by itself at the end: the loop would run until every vehicle left).
    pub fn end_time_s(&self) -> Option<f64> {
        self.end_s.or_else(|| {
            let text = std::fs::read_to_string(self.sumocfg_path()).ok()?;
            crate::sumo_files::sumocfg_end(&text)
        })
    }

    /// The .sumocfg path resolved against the scenario file's directory.
    pub fn sumocfg_path(&self) -> PathBuf {
        if self.sumocfg.is_absolute() {
            return self.sumocfg.clone();
        }
        self.source
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(&self.sumocfg)
    }

    /// Checks that every configured type exists in the simulation.
    pub fn check_types(&self, known: &[String]) -> Result<(), ConfigError> {
        for id in self.types.keys() {
            if !known.contains(id) {
                return Err(ConfigError::Invalid {
                    file: self.source.clone(),
                    message: format!(
                        "[types.{id}]: no vType `{id}` in {} (known: {})",
                        self.sumocfg_path().display(),
                        known.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
sumocfg = "x.sumocfg"
[types.lead]
controller = "cc"
v_cc_kmh = 80
[types.follow]
controller = "acc"
time_gap_s = 1.5
"#;

    #[test]
    fn parses_and_defaults() {
        let cfg = Config::parse(GOOD, Path::new("/a/b/s.toml")).unwrap();
        assert_eq!(cfg.sumocfg_path(), Path::new("/a/b/x.sumocfg"));
        assert_eq!(cfg.truck, "vecto40t");
        let lead = &cfg.types["lead"];
        assert_eq!(lead.set_speeds().unwrap().v_dhsc, 84.0 / 3.6);
        assert!(cfg.types["follow"].is_follower());
        assert!(cfg.check_types(&["lead".into(), "follow".into()]).is_ok());
        let e = cfg.check_types(&["lead".into()]).unwrap_err().to_string();
        assert!(e.contains("[types.follow]") && e.contains("s.toml"), "{e}");
    }

    /// The typed error of `text`'s first bad field.
    fn field_error(text: &str) -> FieldError {
        match Config::parse(text, Path::new("s.toml")) {
            Err(ConfigError::Field { error, .. }) => error,
            other => panic!("expected a field error, got {other:?}"),
        }
    }

    #[test]
    fn a_speed_limit_below_its_set_speed_is_named_by_type_and_field() {
        let e = field_error(&GOOD.replace("v_cc_kmh = 80", "v_cc_kmh = 90"));
        assert_eq!(e.field, "[types.lead] v_dhsc_kmh");
        assert!(e.message.contains("v_cc_kmh = 90"), "{e}");
        let e =
            field_error(&GOOD.replace("time_gap_s = 1.5", "time_gap_s = 1.5\nmax_speed_kmh = 70"));
        assert_eq!(e.field, "[types.follow] max_speed_kmh");
        let e = field_error(&GOOD.replace("time_gap_s = 1.5", "time_gap_s = -1"));
        assert_eq!(e.field, "[types.follow] time_gap_s");
        let e = field_error(&format!("control_period_s = 0\n{GOOD}"));
        assert_eq!(e.field, "control_period_s");
    }

    #[test]
    fn the_predictor_behind_an_mpc_truck_is_optional_and_checked_like_the_predictor() {
        let mpc = GOOD.replace(
            "controller = \"acc\"\ntime_gap_s = 1.5",
            "controller = \"mpc\"\npredictor = \"auto\"",
        );
        let cfg = Config::parse(&mpc, Path::new("s.toml")).unwrap();
        assert!(matches!(
            &cfg.types["follow"],
            TypeControl::Mpc {
                predictor_behind_mpc: None,
                ..
            }
        ));
        let with = mpc.replace("\"auto\"", "\"auto\"\npredictor_behind_mpc = \"learned\"");
        let cfg = Config::parse(&with, Path::new("s.toml")).unwrap();
        assert!(matches!(
            &cfg.types["follow"],
            TypeControl::Mpc { predictor_behind_mpc: Some(p), .. } if p == "learned"
        ));
        let e = field_error(&with.replace("\"learned\"", "\"oracle\""));
        assert_eq!(e.field, "[types.follow] predictor_behind_mpc");
        assert!(e.message.contains("oracle"), "{e}");
    }

    #[test]
    fn the_untrained_fallback_defaults_to_the_truck_prior_and_names_a_bad_value() {
        let mpc = GOOD.replace(
            "controller = \"acc\"\ntime_gap_s = 1.5",
            "controller = \"mpc\"\npredictor = \"auto\"",
        );
        let until = |cfg: &Config| match &cfg.types["follow"] {
            TypeControl::Mpc { until_trained, .. } => *until_trained,
            other => panic!("not an MPC follower: {other:?}"),
        };
        let cfg = Config::parse(&mpc, Path::new("s.toml")).unwrap();
        assert_eq!(until(&cfg), UntrainedFallback::TruckPrior);
        let with = mpc.replace("\"auto\"", "\"auto\"\nuntil_trained = \"constant\"");
        let cfg = Config::parse(&with, Path::new("s.toml")).unwrap();
        assert_eq!(until(&cfg), UntrainedFallback::Constant);
        let bad = mpc.replace("\"auto\"", "\"auto\"\nuntil_trained = \"guess\"");
        let e = Config::parse(&bad, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("guess"), "{e}");
    }

    #[test]
    fn bad_files_name_file_and_field() {
        let p = Path::new("s.toml");
        let e = Config::parse(&GOOD.replace("time_gap_s", "time_gapp_s"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("time_gapp_s"), "{e}");
        let e = Config::parse(&GOOD.replace("\"acc\"", "\"pid\""), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pid"), "{e}");
        let e = Config::parse(&GOOD.replace("v_cc_kmh = 80", "v_cc_kmh = 90"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("[types.lead]") && e.contains("v_dhsc_kmh"),
            "{e}"
        );
        let mpc = GOOD.replace(
            "controller = \"acc\"\ntime_gap_s = 1.5",
            "controller = \"mpc\"\npredictor = \"learning\"",
        );
        let e = Config::parse(&mpc, p).unwrap_err().to_string();
        assert!(
            e.contains("[types.follow]") && e.contains("learning") && e.contains("switched_arx"),
            "{e}"
        );
        let mpc = mpc.replace("learning", "auto");
        assert!(Config::parse(&mpc, p).is_ok());
        let e = Config::parse(
            &format!("{mpc}[types.follow.mpc]\ndesired_gapp_m = 20\n"),
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("s.toml") && e.contains("desired_gapp_m"), "{e}");
        let e = Config::parse(
            &format!("{mpc}[types.follow.mpc]\nmin_gap_fraction = 2\n"),
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("[types.follow]") && e.contains("min_gap_fraction"),
            "{e}"
        );
        // The default control period is 0.1 s: 0.5 s of latency is five periods, 0.25 s is not.
        let late =
            |latency: &str| format!("{mpc}[types.follow.mpc]\nsolve_latency_s = {latency}\n");
        assert!(Config::parse(&late("0.5"), p).is_ok());
        let e = Config::parse(&late("0.25"), p).unwrap_err().to_string();
        assert!(
            e.contains("[types.follow]") && e.contains("solve_latency_s") && e.contains("0.1"),
            "{e}"
        );
        let e = Config::parse(&format!("radar_range_m = 0\n{GOOD}"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("radar_range_m"), "{e}");
        let e = Config::parse(&format!("truck = \"bus\"\n{GOOD}"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bus") && e.contains("vecto40t"), "{e}");
    }

    #[test]
    fn per_type_trucks_set_preset_and_mass_and_bad_ones_are_named() {
        let p = Path::new("s.toml");
        let mixed = format!(
            "{GOOD}[trucks.follow]\npreset = \"thesis\"\nmass_kg = 60000\n[trucks.lead]\nmass_kg = 20000\n"
        );
        let cfg = Config::parse(&mixed, p).unwrap();
        let none = BTreeMap::new();
        let (lead, follow) = (
            cfg.truck_params("lead", &none),
            cfg.truck_params("follow", &none),
        );
        assert_eq!((lead.mass_kg, follow.mass_kg), (20000.0, 60000.0));
        // The follower's preset is the thesis truck (one gear), the leader keeps the file's.
        let vecto = presets::vecto40t();
        assert_eq!(lead.cd_a_m2, vecto.cd_a_m2);
        assert_ne!(follow.cd_a_m2, vecto.cd_a_m2);
        // An unlisted type keeps the file's truck unchanged.
        let plain = Config::parse(GOOD, p).unwrap();
        assert_eq!(plain.truck_params("lead", &none).mass_kg, vecto.mass_kg);

        let e = field_error(&format!("{GOOD}[trucks.follow]\nmass_kg = 500\n"));
        assert_eq!(e.field, "[trucks.follow] mass_kg");
        let e = field_error(&format!("{GOOD}[trucks.follow]\npreset = \"bus\"\n"));
        assert_eq!(e.field, "[trucks.follow] preset");
        assert!(e.message.contains("vecto40t"), "{e}");
        let e = field_error(&format!("{GOOD}[trucks.ghost]\nmass_kg = 30000\n"));
        assert_eq!(e.field, "[trucks.ghost]");
        let e = Config::parse(&format!("{GOOD}[trucks.follow]\nmas_kg = 3\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("mas_kg"), "{e}");
    }

    #[test]
    fn speeds_and_gaps_are_held_to_the_shared_limits() {
        // 150 km/h is refused by scenario files and the FMU too (limits::SET_SPEED_KMH).
        let e = field_error(&GOOD.replace("v_cc_kmh = 80", "v_cc_kmh = 150"));
        assert_eq!(e.field, "[types.lead] v_cc_kmh");
        let e =
            field_error(&GOOD.replace("time_gap_s = 1.5", "time_gap_s = 1.5\nfree_speed_kmh = 5"));
        assert_eq!(e.field, "[types.follow] free_speed_kmh");
        let mpc = GOOD.replace(
            "controller = \"acc\"\ntime_gap_s = 1.5",
            "controller = \"mpc\"\npredictor = \"auto\"",
        );
        let e = field_error(&format!("{mpc}[types.follow.mpc]\ndesired_gap_m = 500\n"));
        assert_eq!(e.field, "[types.follow] mpc.desired_gap_m");
        // Odd but plausible: a warning naming file, type and field, and the run goes on.
        let odd = Config::parse(
            &format!(
                "{}[types.follow.mpc]\ndesired_gap_m = 8\n",
                mpc.replace("v_cc_kmh = 80", "v_cc_kmh = 110\nv_dhsc_kmh = 115")
            ),
            Path::new("s.toml"),
        )
        .unwrap();
        let w = odd.warnings().join("\n");
        assert!(
            w.contains("s.toml: [types.lead] v_cc_kmh") && w.contains("110"),
            "{w}"
        );
        assert!(
            w.contains("[types.follow] mpc.desired_gap_m") && w.contains("4.0 m"),
            "{w}"
        );
        assert!(Config::parse(GOOD, Path::new("s.toml"))
            .unwrap()
            .warnings()
            .is_empty());
    }

    #[test]
    fn vtypes_neither_controlled_nor_sumo_driven_are_warned_about() {
        let known: Vec<String> = ["lead", "follow", "car", "truck_other", "DEFAULT_VEHTYPE"]
            .map(String::from)
            .to_vec();
        let cfg = Config::parse(
            &format!("sumo_driven = [\"car\"]\n{GOOD}"),
            Path::new("s.toml"),
        )
        .unwrap();
        let w = cfg.unlisted_type_warnings(&known);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("`truck_other`") && w[0].contains("s.toml"),
            "{w:?}"
        );
    }

    #[test]
    fn the_run_ends_at_the_sumocfg_end_unless_end_s_says_otherwise() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("x.sumocfg"),
            "<configuration><time><end value=\"900\"/></time></configuration>",
        )
        .unwrap();
        let file = dir.path().join("s.toml");
        assert_eq!(
            Config::parse(GOOD, &file).unwrap().end_time_s(),
            Some(900.0)
        );
        let own = Config::parse(&format!("end_s = 60\n{GOOD}"), &file).unwrap();
        assert_eq!(own.end_time_s(), Some(60.0));
    }

    #[test]
    fn a_route_mass_is_the_truck_mass_and_a_disagreeing_one_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("x.sumocfg"),
            "<configuration><input><route-files value=\"r.rou.xml\"/></input></configuration>",
        )
        .unwrap();
        std::fs::write(
            dir.path().join("r.rou.xml"),
            "<routes><vType id=\"follow\" mass=\"30000\"/><vType id=\"lead\"/></routes>",
        )
        .unwrap();
        let file = dir.path().join("s.toml");
        let cfg = Config::parse(GOOD, &file).unwrap();
        let masses = cfg.route_masses().unwrap();
        assert_eq!(cfg.truck_params("follow", &masses).mass_kg, 30000.0);
        assert_eq!(
            cfg.truck_params("lead", &masses).mass_kg,
            presets::vecto40t().mass_kg
        );
        let same = Config::parse(&format!("{GOOD}[trucks.follow]\nmass_kg = 30000\n"), &file);
        assert!(same.unwrap().route_masses().is_ok());
        let other = Config::parse(&format!("{GOOD}[trucks.follow]\nmass_kg = 60000\n"), &file);
        let e = other.unwrap().route_masses().unwrap_err().to_string();
        assert!(
            e.contains("s.toml")
                && e.contains("[trucks.follow] mass_kg = 60000")
                && e.contains("r.rou.xml")
                && e.contains("30000"),
            "{e}"
        );
    }
}
