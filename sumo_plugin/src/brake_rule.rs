//! Issue 12's string-stability rule for braking: no MPC follower brakes more than
//! [`MAX_RATIO`] times the brake energy of its own leader (`TruckSummary::main_leader`, the
//! vehicle it followed longest) when that leader is a controlled truck of the same run.
//! Followers that saw a cut-in are excepted and counted: a vehicle braked for inside the safe
//! distance is not the platoon's doing.

use serde::Serialize;

/// The largest allowed ratio of a follower's brake energy to its leader's.
pub const MAX_RATIO: f64 = 1.3;

/// One controlled truck as the rule needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct Braking {
    pub id: String,
    /// An MPC follower (the rule is about them only).
    pub mpc: bool,
    pub brake_energy_kj: f64,
    pub cut_ins: usize,
    pub main_leader: Option<String>,
}

/// The rule over one run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BrakeRule {
    /// MPC followers checked: behind a controlled truck, no cut-in.
    pub checked: usize,
    /// Of those, braking more than `MAX_RATIO` x their leader.
    pub over: usize,
    /// MPC followers excepted for a cut-in.
    pub cut_in_excepted: usize,
    /// The largest ratio among the checked (None: none checked; infinite behind a leader that
    /// never braked, which JSON writes as null too, so `over` is the figure to read).
    pub max_ratio: Option<f64>,
}

/// Checks every MPC follower of one run against its own leader.
pub fn check(trucks: &[Braking]) -> BrakeRule {
    let mut rule = BrakeRule::default();
    for t in trucks.iter().filter(|t| t.mpc) {
        if t.cut_ins > 0 {
            rule.cut_in_excepted += 1;
            continue;
        }
        let Some(leader) = t
            .main_leader
            .as_ref()
            .and_then(|id| trucks.iter().find(|l| &l.id == id))
        else {
            // Behind SUMO traffic (or nothing): no leader of ours to compare with.
            continue;
        };
        let ratio = if leader.brake_energy_kj > 0.0 {
            t.brake_energy_kj / leader.brake_energy_kj
        } else if t.brake_energy_kj > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        rule.checked += 1;
        rule.over += usize::from(ratio > MAX_RATIO);
        rule.max_ratio = Some(rule.max_ratio.map_or(ratio, |m: f64| m.max(ratio)));
    }
    rule
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truck(id: &str, mpc: bool, brake: f64, cut_ins: usize, leader: Option<&str>) -> Braking {
        Braking {
            id: id.into(),
            mpc,
            brake_energy_kj: brake,
            cut_ins,
            main_leader: leader.map(str::to_string),
        }
    }

    #[test]
    fn each_follower_is_held_to_its_own_leader_and_cut_ins_are_excepted() {
        let run = [
            truck("lead", false, 4000.0, 0, Some("car")),
            // 1.25x the CC/LACC leader: within the rule.
            truck("f1", true, 5000.0, 0, Some("lead")),
            // 1.4x f1 (but 1.75x the platoon leader): over, against f1.
            truck("f2", true, 7000.0, 0, Some("f1")),
            // Far over, but after a cut-in: excepted.
            truck("f3", true, 30000.0, 1, Some("f2")),
            // Behind SUMO traffic only: not checked.
            truck("f4", true, 9000.0, 0, Some("trucks.3")),
        ];
        let r = check(&run);
        assert_eq!((r.checked, r.over, r.cut_in_excepted), (2, 1, 1));
        assert!((r.max_ratio.unwrap() - 1.4).abs() < 1e-12);
    }

    #[test]
    fn a_follower_braking_behind_a_leader_that_never_braked_is_over() {
        let run = [
            truck("lead", false, 0.0, 0, None),
            truck("f1", true, 1.0, 0, Some("lead")),
            truck("f2", true, 0.0, 0, Some("f1")),
        ];
        let r = check(&run);
        assert_eq!((r.checked, r.over), (2, 1));
        assert_eq!(r.max_ratio, Some(f64::INFINITY));
        assert_eq!(check(&[]), BrakeRule::default());
    }
}
