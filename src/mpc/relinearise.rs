//! One more QP solve around the plan itself when the plan left its linearisation point.
//!
//! The QP is linearised around a nominal speed profile (the last plan): the traction limit is
//! the power limit at the nominal speed, the drag `k_a (2 vbar v - vbar^2)` is its tangent
//! there. A plan far below that profile is judged with a wrong model: its truck gets a fraction
//! of the traction it has at its real speed and, below half the nominal speed, a drag that
//! pushes it forward. When the situation changes from one solve to the next (a leader seen
//! braking, a slower prediction), the new optimum lies far from the old plan and the first
//! solve can be an artefact of the old linearisation (SUMO hilly20, seed 1, the last truck of
//! the LACC platoon at 4.9 km: behind a leader slowing at 0.6 m/s^2 the plan braked at
//! 6 m/s^2 for a second, then crawled at 4 m/s with the traction capped at the power limit of
//! 25 m/s). Solving once more around the first plan's speeds (one Gauss-Newton step of the
//! nonlinear problem) puts the model where the plan is.

use crate::road::Road;

use super::plan::interp_clamped;
use super::qp::{MpcQp, QpInstance, QpResult};

/// A plan whose speed leaves the nominal profile by more than this anywhere [m/s] is solved
/// again around its own speeds: the tangent drag is off by `k_a dv^2`, about 0.3 kN (1 % of a
/// 40 t truck's climbing force) at 3 m/s for a truck's k_a of about 3.4 N s^2/m^2.
pub(super) const RELINEARISE_MPS: f64 = 3.0;

/// Solves `inst`, and once more around the plan's own speeds when they leave the instance's
/// nominal profile by more than [`RELINEARISE_MPS`]; returns the instance of the result taken
/// (the second when it is usable) and the result.
pub(super) fn solve_relinearised(
    qp: &mut MpcQp,
    inst: QpInstance,
    road: &Road,
) -> (QpInstance, QpResult) {
    let first = qp.solve(&inst, road);
    let Some(plan) = first.plan.as_ref() else {
        return (inst, first);
    };
    let dt = inst.sample_dt_s;
    let planned: Vec<f64> = (0..inst.nominal_v.len())
        .map(|k| interp_clamped(&plan.tau, &plan.v, k as f64 * dt))
        .collect();
    let off = planned
        .iter()
        .zip(&inst.nominal_v)
        .map(|(p, n)| (p - n).abs())
        .fold(0.0, f64::max);
    if off <= RELINEARISE_MPS {
        return (inst, first);
    }
    let mut again = inst.clone();
    again.nominal_v = planned;
    again.nominal_v[0] = inst.v0;
    let second = qp.solve(&again, road);
    if second.plan.is_some() {
        // Both solves' time is the cost of this plan.
        let solve_ms = first.solve_ms + second.solve_ms;
        (again, QpResult { solve_ms, ..second })
    } else {
        (inst, first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::MpcConfig;
    use crate::road::RoadBuilder;
    use crate::vehicle::presets;

    /// The largest distance of the plan's speeds from the instance's nominal profile [m/s].
    fn off_nominal(inst: &QpInstance, res: &QpResult) -> f64 {
        let plan = res.plan.as_ref().expect("a plan");
        (0..inst.nominal_v.len())
            .map(|k| (interp_clamped(&plan.tau, &plan.v, k as f64) - inst.nominal_v[k]).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_plan_far_from_its_nominal_is_solved_again_around_itself() {
        // Level road, own truck at 25 m/s with the last plan's 25 m/s as nominal, the leader
        // 60 m ahead stopping at 1 m/s^2: the plan has to stop, 25 m/s off its nominal.
        let cfg = MpcConfig::default();
        let road = RoadBuilder::new("flat", 10.0).flat(20_000.0).build();
        let mut qp = MpcQp::new(cfg.grid(), cfg.qp_settings(), presets::vecto40t());
        let n = 151;
        let leader_v: Vec<f64> = (0..n).map(|k| (24.0 - k as f64).max(0.0)).collect();
        let mut rear = vec![1060.0];
        for k in 1..n {
            rear.push(rear[k - 1] + 0.5 * (leader_v[k - 1] + leader_v[k]));
        }
        let inst = QpInstance {
            v0: 25.0,
            s0: 1000.0,
            gear: 11,
            u_prev_n: 0.0,
            sample_dt_s: 1.0,
            leader_safe_s: rear.clone(),
            leader_rear_s: rear,
            leader_v,
            nominal_v: vec![25.0; n],
        };
        let first = qp.solve(&inst, &road);
        assert!(off_nominal(&inst, &first) > RELINEARISE_MPS);
        let (again, second) = solve_relinearised(&mut qp, inst.clone(), &road);
        assert_ne!(again.nominal_v, inst.nominal_v, "not solved again");
        // Around its own speeds the model is right where the plan drives: the second plan
        // stays closer to its linearisation point than the first did to its own.
        assert!(off_nominal(&again, &second) < off_nominal(&inst, &first));
        // It still stops behind the leader at the safe distance (the QP's soft gap may give
        // up a few centimetres).
        let plan = second.plan.as_ref().unwrap();
        let safe = cfg.safe_gap_m();
        assert!(plan.gap.iter().all(|&g| g > safe - 0.1), "{:?}", plan.gap);
        assert!(*plan.v.last().unwrap() < 0.5);
        // A plan near its nominal is solved once: around the second plan's own speeds.
        let mut near = again.clone();
        near.nominal_v = (0..n)
            .map(|k| interp_clamped(&plan.tau, &plan.v, k as f64))
            .collect();
        near.nominal_v[0] = near.v0;
        let (kept, res) = solve_relinearised(&mut qp, near.clone(), &road);
        assert!(off_nominal(&near, &res) <= RELINEARISE_MPS);
        assert_eq!(kept.nominal_v, near.nominal_v);
    }
}
