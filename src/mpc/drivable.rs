//! The leader prediction held to what a truck can drive: no faster than a truck like the
//! follower reaches at full traction on the road ahead.
//!
//! A prediction that has the leader hold its speed up a climb no truck can hold it on (the
//! constant-speed assumption, a predictor not trained yet, a model fitted on other roads)
//! promises a leader running away while the follower crawls. The MPC's gap terms then pay for a
//! run-up: it brakes now to open the gap and charges the climb at its top speed (SUMO hilly20,
//! seed 1, the follower behind the LACC leader at 10.0 km: 12 s at up to 22 kN of brake with
//! the leader at constant speed, the gap from 23 to 39 m), and the truck behind it, whose own
//! prediction knows nothing of that plan, meets a leader braking for no reason it can see and
//! stops hard on the safety law. Capping the prediction with the reach of a truck like the
//! follower (the assumption the robust safety bound makes already) removes the promise; where
//! the prediction is slower than that reach, or the leader is lighter or stronger than the
//! follower and so faster uphill than the cap, the leader is predicted closer than it will be:
//! the safe side.

use crate::predict::Trajectory;
use crate::road::Road;
use crate::vehicle::TruckParams;

/// Slack on the reach [m/s]: the leader's true speed may exceed this truck model's reach by
/// its speed noise at the start (0.125 m/s radar noise, 2.4 sigma), the drag it saves from a
/// follower close behind (about 0.02 m/s on a climb) and the model's own error (Euler steps,
/// gear choice; 0.004 m/s behind a CC truck like the follower in `tests/mpc.rs`). Next to the
/// 8 m/s a constant speed promises up a 5 % climb it is nothing.
const REACH_MARGIN_MPS: f64 = 0.3;

/// `traj` with every speed capped by the reach of a truck with `params` at full traction from
/// the trajectory's first point, plus [`REACH_MARGIN_MPS`] (explicit Euler on its samples, as
/// the QP's drivable nominal; the reach restarts where the prediction is slower), positions
/// integrated again (trapezoid). Returned as it came where the cap never binds.
pub(super) fn cap_to_truck_reach(
    traj: Trajectory,
    params: &TruckParams,
    road: &Road,
) -> Trajectory {
    let n = traj.len();
    if n < 2 || traj.s.len() != n || traj.v.len() != n {
        return traj;
    }
    let mut v = Vec::with_capacity(n);
    let mut s = Vec::with_capacity(n);
    v.push(traj.v[0].max(0.0));
    s.push(traj.s[0]);
    // The model truck's reach, restarted wherever the prediction is slower; the margin is
    // added to the cap only, so it does not compound from step to step.
    let mut reach = v[0];
    let mut capped = false;
    for k in 1..n {
        let h = traj.t[k] - traj.t[k - 1];
        let gear = params.shift.initial_gear(params, reach);
        let accel = (params.max_traction_force(reach)
            - params.resistance_on(reach, road.slope(s[k - 1])))
            / params.m_tot(gear);
        reach = (reach + h * accel).max(0.0);
        let cap = reach + REACH_MARGIN_MPS;
        let vk = if traj.v[k] > cap {
            capped = true;
            cap
        } else {
            traj.v[k]
        };
        reach = reach.min(vk);
        v.push(vk);
        s.push(s[k - 1] + 0.5 * h * (v[k - 1] + vk));
    }
    if !capped {
        return traj;
    }
    Trajectory { s, v, ..traj }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::presets;

    /// Level for 1 km, then a 5 % climb.
    fn climb() -> Road {
        crate::road::RoadBuilder::new("climb", 10.0)
            .flat(1000.0)
            .ramp(19_000.0, 0.05)
            .build()
    }

    #[test]
    fn a_constant_speed_up_a_climb_is_capped_at_the_crawl_speed_and_level_road_is_untouched() {
        let p = presets::by_name("vecto40t").unwrap();
        let road = climb();
        let constant = Trajectory::from_speeds(0.0, 0.0, 1.0, vec![22.0; 201]);
        let capped = cap_to_truck_reach(constant.clone(), &p, &road);
        // On the level 22 m/s is below the truck's top speed at full power: unchanged.
        let k_level = (0..201).find(|&k| constant.s[k] > 900.0).unwrap();
        for k in 0..=k_level {
            assert_eq!(capped.v[k], 22.0);
        }
        // Up 5 % a 40 t truck's full power (about 300 kW) holds P / (m g sin a) ~ 15 m/s less
        // rolling and air resistance: the capped speed ends well below 22 m/s and at or below
        // the steady climb speed, and never rises above the prediction.
        let end = *capped.v.last().unwrap();
        let power_bound = 330e3 / (p.mass_kg * 9.81 * 0.05);
        assert!(end < power_bound && end > 0.5 * power_bound, "end {end}");
        assert!(capped.v.iter().zip(&constant.v).all(|(c, v)| c <= v));
        // Positions integrate the capped speeds.
        let k = 150;
        let expected: f64 = (1..=k).map(|i| 0.5 * (capped.v[i - 1] + capped.v[i])).sum();
        assert!((capped.s[k] - expected).abs() < 1e-9);
    }

    #[test]
    fn a_prediction_a_truck_can_drive_comes_back_unchanged() {
        let p = presets::by_name("vecto40t").unwrap();
        let road = climb();
        // Slowing from 22 to 10 m/s before the climb: always below the reach.
        let v: Vec<f64> = (0..120)
            .map(|k| (22.0 - 0.2 * k as f64).max(10.0))
            .collect();
        let slow = Trajectory::from_speeds(0.0, 0.0, 1.0, v);
        assert_eq!(cap_to_truck_reach(slow.clone(), &p, &road), slow);
    }
}
