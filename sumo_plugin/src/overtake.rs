//! Lane changes of the controlled trucks (issue 12): SUMO's lane-change model decides when a
//! truck changes lanes, our controllers keep the speed (`setSpeed` every step).
//!
//! - A CC/LACC leader listed in the scenario's `overtake` overtakes slower traffic by SUMO's
//!   LC2013 speed-gain rule, with its set speed as the speed it wants (SUMO's speed factor) and
//!   the route file's keep-right rule to return.
//! - A follower listed there changes lanes with the controlled truck it follows (its platoon
//!   leader), through a TraCI lane-change request that SUMO carries out only when the gaps in the
//!   other lane are safe by its own model; it never overtakes on its own (a follower that
//!   overtook its platoon leader on a climb would break the platoon up).
//! - Types not listed keep the route file's behaviour (ours: no speed-gain changes).

use serde::{Deserialize, Serialize};

use crate::config::{Config, TypeControl};
use crate::route::RouteGeometry;
use crate::sumo::{Leader, Result, Sumo};

/// SUMO's default lane-change mode (1621) without speed-gain (bits 4-5) and keep-right (bits
/// 6-7) changes: strategic and cooperative changes stay, TraCI requests respect the other
/// drivers' gaps (bits 8-9 = 2), as for SUMO's own vehicles.
pub const WITH_LEADER_LANE_CHANGE_MODE: i32 = 1541;

/// SUMO's default speed mode (31) plus bit 6, which lets `setSpeed` exceed the lane's speed
/// limit times the speed factor: the speed factor becomes the lane-change model's wanted speed
/// only, never a cap on our controller's (downhill speed control runs above the set speed).
pub const OVERTAKE_SPEED_MODE: i32 = 95;

/// LC2013's speed-gain look-ahead [s]: the model counts the speed it will have behind a slower
/// vehicle when the room it has above its secure gap (about 11-15 m at 80 km/h with the vType's
/// 6 m/s^2 decel) closes within this time at the speed difference. Our ACC holds 1.8 s (about 40
/// m), so about 30 m of room: 20 s makes a vehicle 1.5 m/s (5 km/h) or more below the set speed
/// worth overtaking, as a truck driver would. SUMO's default 0 counts only the secure gap, which
/// a truck 1.8 s behind never reaches (it never overtook anything in regional26 then), and 5 s
/// only vehicles 6 m/s slower.
pub const SPEED_GAIN_LOOKAHEAD_S: f64 = 20.0;

/// How long one lane-change request of a follower stays open [s]; it is renewed every step
/// while the platoon leader is in another lane.
const REQUEST_S: f64 = 1.0;

/// A vehicle ahead counts as slower traffic for [`LaneChanges`]'s time figure when it is this
/// much below the truck's set speed [m/s] ...
pub const SLOWER_BY_MPS: f64 = 1.0;
/// ... and within this time gap [s] (where an ACC at 1.8 s is held back by it).
pub const SLOWER_WITHIN_S: f64 = 4.0;

/// The scenario's `overtake`: `true` (every controlled type), `false` (none, the default) or a
/// list of controlled vType ids.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "OvertakeRepr", into = "OvertakeRepr")]
pub enum Overtake {
    All(bool),
    Types(Vec<String>),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "overtake: expected true, false or a list of controlled vType ids"
)]
enum OvertakeRepr {
    Flag(bool),
    Types(Vec<String>),
}

impl TryFrom<OvertakeRepr> for Overtake {
    type Error = String;
    fn try_from(r: OvertakeRepr) -> std::result::Result<Overtake, String> {
        Ok(match r {
            OvertakeRepr::Flag(b) => Overtake::All(b),
            OvertakeRepr::Types(t) => Overtake::Types(t),
        })
    }
}

impl From<Overtake> for OvertakeRepr {
    fn from(o: Overtake) -> OvertakeRepr {
        match o {
            Overtake::All(b) => OvertakeRepr::Flag(b),
            Overtake::Types(t) => OvertakeRepr::Types(t),
        }
    }
}

impl Default for Overtake {
    fn default() -> Overtake {
        Overtake::All(false)
    }
}

impl Overtake {
    pub fn includes(&self, vtype: &str) -> bool {
        match self {
            Overtake::All(b) => *b,
            Overtake::Types(t) => t.iter().any(|x| x == vtype),
        }
    }

    /// The listed ids that are not controlled types (each an error in the file).
    pub fn unknown<'a>(&'a self, controlled: &[&str]) -> Vec<&'a str> {
        match self {
            Overtake::All(_) => Vec::new(),
            Overtake::Types(t) => t
                .iter()
                .map(String::as_str)
                .filter(|x| !controlled.contains(x))
                .collect(),
        }
    }
}

/// What one truck does about lanes.
#[derive(Debug, Clone, PartialEq)]
pub enum LanePolicy {
    /// The route file's lane-change behaviour.
    Keep,
    /// Overtake slower traffic by SUMO's speed-gain rule (CC/LACC leaders).
    Overtake,
    /// Change lanes with the controlled truck followed (`controlled`: the controlled vTypes).
    WithLeader { controlled: Vec<String> },
}

/// The lane policy and set speed of a truck of `vtype`.
pub fn for_type(cfg: &Config, vtype: &str, control: &TypeControl) -> LaneChanges {
    let kmh = match *control {
        TypeControl::Cc { v_cc_kmh, .. } | TypeControl::Lacc { v_cc_kmh, .. } => v_cc_kmh,
        TypeControl::Acc { free_speed_kmh, .. } | TypeControl::Mpc { free_speed_kmh, .. } => {
            free_speed_kmh
        }
    };
    let policy = if !cfg.overtake.includes(vtype) {
        LanePolicy::Keep
    } else if control.is_follower() {
        LanePolicy::WithLeader {
            controlled: cfg.types.keys().cloned().collect(),
        }
    } else {
        LanePolicy::Overtake
    };
    LaneChanges::new(policy, leadpredict::units::kmh(kmh))
}

/// One truck's lane policy and what it did: lane changes, and the time spent close behind
/// slower traffic.
#[derive(Debug, Clone)]
pub struct LaneChanges {
    pub policy: LanePolicy,
    /// The truck's set speed [m/s] (CC/LACC `v_cc_kmh`, a follower's `free_speed_kmh`).
    set_speed_mps: f64,
    set_up: bool,
    /// Last lane index and route index (None: on a junction's internal lane).
    last: Option<(i32, i32)>,
    pub lane_changes: u32,
    pub behind_slower_s: f64,
    /// The controlled truck a `WithLeader` follower goes with.
    platoon_leader: Option<String>,
}

impl LaneChanges {
    pub fn new(policy: LanePolicy, set_speed_mps: f64) -> LaneChanges {
        LaneChanges {
            policy,
            set_speed_mps,
            set_up: false,
            last: None,
            lane_changes: 0,
            behind_slower_s: 0.0,
            platoon_leader: None,
        }
    }

    /// Called every step after the truck's state and radar target are read: sets SUMO up on the
    /// first call, counts lane changes and time behind slower traffic, and sends a follower after
    /// its platoon leader. `own` is (on a junction, route position [m]); `target` the radar
    /// target and whether it is new.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        sumo: &mut Sumo,
        id: &str,
        (on_junction, s_m, v_mps): (bool, f64, f64),
        (target, new_target): (Option<&Leader>, bool),
        geometry: &RouteGeometry,
        range_m: f64,
        dt: f64,
    ) -> Result<()> {
        if !self.set_up {
            self.set_up = true;
            self.set_up_sumo(sumo, id)?;
        }
        let (lane, route_index, _) = sumo.lane_state(id)?;
        let now = (!on_junction).then_some((lane, route_index));
        if let (Some((l0, r0)), Some((l1, r1))) = (self.last, now) {
            if r0 == r1 && l0 != l1 {
                self.lane_changes += 1;
            }
        }
        if now.is_some() {
            self.last = now;
        }
        if let Some(t) = target {
            if is_slower_traffic(t, v_mps, self.set_speed_mps) {
                self.behind_slower_s += dt;
            }
        }
        if let LanePolicy::WithLeader { controlled } = &self.policy {
            if new_target {
                if let Some(t) = target {
                    if controlled.contains(&sumo.vehicle_type(&t.id)?) {
                        self.platoon_leader = Some(t.id.clone());
                    }
                }
            }
            self.follow_platoon_leader(sumo, id, (lane, s_m), target, geometry, range_m)?;
        }
        Ok(())
    }

    fn set_up_sumo(&self, sumo: &mut Sumo, id: &str) -> Result<()> {
        match self.policy {
            LanePolicy::Keep => {}
            LanePolicy::Overtake => {
                sumo.set_speed_mode(id, OVERTAKE_SPEED_MODE)?;
                let limit = sumo.lane_max_speed(&sumo.lane_id(id)?)?;
                if limit > 0.0 {
                    sumo.set_speed_factor(id, self.set_speed_mps / limit)?;
                }
                sumo.set_parameter(id, "laneChangeModel.lcSpeedGain", "1")?;
                sumo.set_parameter(
                    id,
                    "laneChangeModel.lcSpeedGainLookahead",
                    &SPEED_GAIN_LOOKAHEAD_S.to_string(),
                )?;
            }
            LanePolicy::WithLeader { .. } => {
                sumo.set_lane_change_mode(id, WITH_LEADER_LANE_CHANGE_MODE)?;
            }
        }
        Ok(())
    }

    /// While the platoon leader is ahead within radar range in another lane, asks SUMO to move
    /// there; forgets it once it is gone, behind, or out of range.
    fn follow_platoon_leader(
        &mut self,
        sumo: &mut Sumo,
        id: &str,
        (lane, s_m): (i32, f64),
        target: Option<&Leader>,
        geometry: &RouteGeometry,
        range_m: f64,
    ) -> Result<()> {
        let Some(p) = self.platoon_leader.clone() else {
            return Ok(());
        };
        if target.is_some_and(|t| t.id == p) {
            return Ok(());
        }
        // A vehicle that left the network cannot be asked for (SUMO raises an error).
        let Ok((p_lane, p_index, p_pos)) = sumo.lane_state(&p) else {
            self.platoon_leader = None;
            return Ok(());
        };
        // Platoon members share the route, so the leader's position is on ours.
        let ahead = geometry.position_on(p_index.max(0) as usize, false, p_pos) - s_m;
        if !(0.0..=range_m).contains(&ahead) {
            self.platoon_leader = None;
        } else if p_lane != lane
            // Only into the gap right behind it: moving over while a slower vehicle it has just
            // passed is still ahead in its lane would put us behind that vehicle.
            && sumo.side_leader(id, p_lane > lane)?.as_deref() == Some(p.as_str())
        {
            sumo.change_lane(id, p_lane, REQUEST_S)?;
        }
        Ok(())
    }
}

/// Whether `target` holds a truck at `v_mps` with set speed `set_speed_mps` below it: clearly
/// slower than the set speed and close enough in time to hold an ACC back.
pub fn is_slower_traffic(target: &Leader, v_mps: f64, set_speed_mps: f64) -> bool {
    target.speed_mps < set_speed_mps - SLOWER_BY_MPS
        && target.gap_m < SLOWER_WITHIN_S * v_mps.max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct File {
        #[serde(default)]
        overtake: Overtake,
    }

    #[test]
    fn overtake_accepts_flags_and_lists_and_names_bad_values() {
        let f: File = toml::from_str("").unwrap();
        assert!(!f.overtake.includes("a"));
        let f: File = toml::from_str("overtake = true").unwrap();
        assert!(f.overtake.includes("a"));
        let f: File = toml::from_str("overtake = [\"a\"]").unwrap();
        assert!(f.overtake.includes("a") && !f.overtake.includes("b"));
        assert_eq!(f.overtake.unknown(&["b"]), vec!["a"]);
        let e = toml::from_str::<File>("overtake = \"yes\"")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("expected true, false or a list"), "{e}");
    }

    #[test]
    fn a_scenario_naming_an_uncontrolled_type_is_refused() {
        let text = |overtake: &str| {
            format!(
                "sumocfg = \"x.sumocfg\"\novertake = {overtake}\n\
                 [types.lead]\ncontroller = \"cc\"\n"
            )
        };
        let file = std::path::Path::new("s.toml");
        let cfg = Config::parse(&text("[\"lead\"]"), file).unwrap();
        assert!(cfg.overtake.includes("lead"));
        let e = Config::parse(&text("[\"car\"]"), file)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml") && e.contains("overtake lists `car`"),
            "{e}"
        );
        let e = Config::parse(&text("1"), file).unwrap_err().to_string();
        assert!(e.contains("expected true, false or a list"), "{e}");
    }

    #[test]
    fn slower_traffic_is_slow_and_close() {
        let at = |gap_m, speed_mps| Leader {
            id: "x".into(),
            gap_m,
            speed_mps,
        };
        // 22.2 m/s set speed: a car at 17 m/s 40 m ahead (1.8 s) holds the truck back ...
        assert!(is_slower_traffic(&at(40.0, 17.0), 22.2, 22.2));
        // ... one 200 m ahead (9 s) does not yet, nor one at the set speed.
        assert!(!is_slower_traffic(&at(200.0, 17.0), 22.2, 22.2));
        assert!(!is_slower_traffic(&at(40.0, 22.0), 22.2, 22.2));
    }
}
