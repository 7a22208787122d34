//! The full problem without its slack, in the stage form of [`super::riccati`], and the check
//! that its optimum is the full problem's.
//!
//! State at node k: `(v_k, z_k, w_k)` with `w_k = Fp_{k-1} - B_{k-1}` the net force of the
//! previous interval (`w_0` the force applied last), so that the force-rate term is a stage
//! cost `w_smooth (Fp_k - B_k - w_k)^2 / h`; input of interval k: `(Fp_k, B_k)`. The equalities
//! of [`super::problem`] are solved for `v_{k+1}` and `z_{k+1}`. Every inequality of the full
//! problem other than the soft minimum gap is a bound on an input or a state (`-D <= Fp <=
//! Fp_max`, `0 <= B <= B_max`, `0 <= v <= v_cap`); the minimum gap is the hard bound
//! `z <= bound`. As for the fast problem ([`super::fast`]), that optimum is the full one when
//! no minimum-gap multiplier exceeds `w_slack_lin h` (then `e = 0`).

use nalgebra::{SMatrix, SVector};

use super::grid::{OnGrid, QpInstance};
use super::problem::{Assembled, Layout, Stage, BR, E, FP, V, Z};
use super::riccati::{IpmSettings, IpmStatus, RiccatiIpm, StageData};
use super::solver::solve_assembled;
use super::MpcQp;
use crate::road::Road;

/// State slots.
const SV: usize = 0;
const SZ: usize = 1;
const SW: usize = 2;
/// Input slots.
const UF: usize = 0;
const UB: usize = 1;

pub(super) type FollowerStage = StageData<3, 2>;
pub(super) type FollowerIpm = RiccatiIpm<3, 2>;

/// Residual duality gap, relative to the objective, at which the stage-wise solve stops: ten
/// times below the 1e-6 by which its optimum may differ from clarabel's (worst objective 7.8e-8,
/// 8.7e-8 and 1.6e-7 relative to clarabel's full problem solved to 1e-8 on the test's instances
/// and on the two sets of `examples/mpc_steps.rs`, behind CC and LACC). At 1e-8 every
/// solve took half an iteration more (12.58 against 12.09 on the benchmark's instances, 3.4 %
/// of the step) and the closed-loop fuel moved by at most 0.025 % (long_haul_cc).
pub(super) const STAGEWISE_TOLERANCE: f64 = 1e-7;

pub(super) fn new_ipm(max_iter: u32) -> FollowerIpm {
    RiccatiIpm::new(IpmSettings {
        max_iter,
        tolerance: STAGEWISE_TOLERANCE,
    })
}

/// The stage-wise outcome: iterations, and the solution in the full layout when it is the
/// full problem's optimum.
pub(super) struct StagewiseOutcome {
    pub(super) iterations: u32,
    pub(super) x_full: Option<Vec<f64>>,
}

impl MpcQp {
    /// The initial state and the stages of one instance.
    pub(super) fn stage_form(
        &self,
        inst: &QpInstance,
        og: &OnGrid,
        st: &[Stage],
    ) -> (SVector<f64, 3>, Vec<FollowerStage>) {
        let g = &self.grid;
        let n = g.steps();
        let w = &self.settings.weights;
        let d_des = self.settings.desired_gap_m;
        let d_min = self.settings.min_gap_m;
        let c: Vec<f64> = og
            .leader_rear_s
            .iter()
            .map(|&rear| rear - inst.s0 - d_des)
            .collect();
        let x0 = SVector::<f64, 3>::new(inst.v0.max(0.0), -c[0], inst.u_prev_n / 1000.0);
        let net = SVector::<f64, 2>::new(1.0, -1.0);
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let h = g.h[k];
            let sg = &st[k];
            let mut s = FollowerStage::empty();
            // c_next v_{k+1} + c_cur v_k - h Fp + h B - h dpg z_k = h (const - dpg d_des).
            let c_next = sg.m + h * sg.ka_vbar;
            let c_cur = -sg.m + h * sg.ka_vbar;
            let dpg = sg.drag_per_gap;
            let mut row_v = SMatrix::<f64, 1, 3>::zeros();
            row_v[SV] = -c_cur / c_next;
            row_v[SZ] = h * dpg / c_next;
            let b_v = SMatrix::<f64, 1, 2>::new(h / c_next, -h / c_next);
            let c_v = h * (sg.const_force - dpg * d_des) / c_next;
            // z_{k+1} = z_k + h/2 (v_k + v_{k+1}) - (c_{k+1} - c_k).
            let mut row_z = row_v * (0.5 * h);
            row_z[SV] += 0.5 * h;
            row_z[SZ] += 1.0;
            s.a.set_row(SV, &row_v);
            s.a.set_row(SZ, &row_z);
            s.b.set_row(SV, &b_v);
            s.b.set_row(SZ, &(b_v * (0.5 * h)));
            s.b.set_row(SW, &net.transpose());
            s.c[SV] = c_v;
            s.c[SZ] = 0.5 * h * c_v - (c[k + 1] - c[k]);
            // Cost, term by term as in `assemble`.
            let ws = self.smooth_weight(k);
            s.r_mat = SMatrix::from_diagonal(&SVector::<f64, 2>::new(
                2.0 * (w.regularisation + w.fuel * sg.price.quad) * h,
                2.0 * w.brake_quad * h,
            )) + net * net.transpose() * (2.0 * ws);
            s.s_mat.set_column(SW, &(net * (-2.0 * ws)));
            s.r_vec = SVector::<f64, 2>::new(w.fuel * h * sg.price.lin, w.brake * h * sg.vbar);
            let (wg, wv) = self.node_weights(k);
            let w_next = if k + 1 < n {
                2.0 * self.smooth_weight(k + 1)
            } else {
                0.0
            };
            s.q_mat = SMatrix::from_diagonal(&SVector::<f64, 3>::new(2.0 * wv, 2.0 * wg, w_next));
            s.q_vec[SV] = -2.0 * wv * og.leader_v[k + 1];
            // Bounds.
            let tau = g.tau[k + 1];
            s.u_lo = SVector::<f64, 2>::new(-sg.drag, 0.0);
            s.u_hi = SVector::<f64, 2>::new(sg.f_max, sg.b_max);
            s.x_lo[SV] = 0.0;
            s.x_hi[SV] = self.settings.v_max_mps.max(inst.v0 - 2.0 * tau);
            s.x_hi[SZ] = og.leader_safe_s[k + 1] - inst.s0 - d_min - c[k + 1];
            out.push(s);
        }
        (x0, out)
    }

    /// Solves the instance stage-wise; the solution in the full layout (slack 0) when it is the
    /// full problem's optimum.
    pub(super) fn solve_stagewise(
        &mut self,
        inst: &QpInstance,
        og: &OnGrid,
        st: &[Stage],
    ) -> StagewiseOutcome {
        let (x0, stages) = self.stage_form(inst, og, st);
        let res = self.stagewise.solve(&x0, &stages);
        let mut outcome = StagewiseOutcome {
            iterations: res.iterations,
            x_full: None,
        };
        if res.status != IpmStatus::Solved {
            return outcome;
        }
        let w_slack = self.settings.weights.slack_lin;
        let pt = &res.point;
        let slack_free = pt
            .dx
            .iter()
            .zip(&self.grid.h)
            .all(|(d, &h)| d.z_hi[SZ] <= w_slack * h);
        if !slack_free {
            return outcome;
        }
        let mut x = vec![0.0; 5 * stages.len()];
        for (k, (u, xs)) in pt.u.iter().zip(&pt.x).enumerate() {
            x[5 * k + FP] = u[UF];
            x[5 * k + BR] = u[UB];
            x[5 * k + V] = xs[SV];
            x[5 * k + Z] = xs[SZ];
            x[5 * k + E] = 0.0;
        }
        outcome.x_full = Some(x);
        outcome
    }
}

/// How far the stage-wise optimum of one instance is from clarabel's (see
/// [`MpcQp::cross_check`]).
#[derive(Debug, Clone, Copy)]
pub struct CrossCheck {
    /// |objective - clarabel's| / max(|clarabel's|, 1), both in the full problem's cost.
    pub objective_rel: f64,
    /// Largest equality residual or inequality violation of the full problem at the stage-wise
    /// solution.
    pub constraint: f64,
}

impl MpcQp {
    /// Solves `inst` stage-wise and with clarabel's full problem, and compares the two optima in
    /// the full problem's terms. None when either solver gives no optimum (or the stage-wise
    /// one needs the slack, where clarabel takes over anyway).
    pub fn cross_check(&mut self, inst: &QpInstance, road: &Road) -> Option<CrossCheck> {
        if !self.check(inst) {
            return None;
        }
        let n = self.grid.steps();
        let og = self.on_grid(inst);
        let st = self.stages(inst, &og, road);
        let asm = self.assemble(inst, &og, &st, Layout::FULL);
        let nx = Layout::FULL.nv() * n;
        let (status, _, reference) = solve_assembled(&mut self.full, &self.settings, nx, &asm);
        let x = self.solve_stagewise(inst, &og, &st).x_full?;
        if !status.usable() {
            return None;
        }
        let (obj_ref, _, _) = evaluate(&asm, n, &reference.x);
        let (obj, eq, ineq) = evaluate(&asm, n, &x);
        Some(CrossCheck {
            objective_rel: (obj - obj_ref).abs() / obj_ref.abs().max(1.0),
            constraint: eq.max(ineq),
        })
    }
}

/// The full problem's objective `1/2 x'Px + q'x`, its largest equality residual and its
/// largest inequality violation at `x`.
fn evaluate(asm: &Assembled, n: usize, x: &[f64]) -> (f64, f64, f64) {
    let mut obj: f64 = asm.q.iter().zip(x).map(|(q, x)| q * x).sum();
    for (&(i, j), &v) in asm.p.ij.iter().zip(&asm.p.v) {
        // Upper triangle: an off-diagonal entry stands for both halves.
        let both = if i == j { 0.5 } else { 1.0 };
        obj += both * v * x[i] * x[j];
    }
    let mut ax = vec![0.0; asm.b.len()];
    for (&(i, j), &v) in asm.a.ij.iter().zip(&asm.a.v) {
        ax[i] += v * x[j];
    }
    let r: Vec<f64> = ax.iter().zip(&asm.b).map(|(a, b)| a - b).collect();
    let eq = r[..2 * n].iter().fold(0.0, |m: f64, r| m.max(r.abs()));
    let ineq = r[2 * n..].iter().fold(0.0, |m: f64, &r| m.max(r));
    (obj, eq, ineq)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::qp::fast::tests::{closing_in, recorded_instances, two_hills};
    use crate::mpc::qp::{MpcWeights, QpResult};
    use crate::mpc::MpcConfig;
    use crate::road::RoadBuilder;
    use crate::vehicle::presets;

    #[test]
    fn the_stagewise_optimum_is_clarabels_on_recorded_instances() {
        // Clarabel solves the full problem to 1e-8 (the reference); the stage-wise solver must
        // find the same optimum: the objective within 1e-6 relative and the constraints of the
        // full problem within 1e-6 (the acceptance). The stage form is derived from the
        // same stages as the assembled problem, so a slip in a dynamics or cost coefficient
        // moves the objective or the residuals far beyond that.
        let road = two_hills();
        let instances = recorded_instances(&road);
        let cfg = MpcConfig {
            tolerance: 1e-8,
            refine_kkt: true,
            ..MpcConfig::default()
        };
        let mut qp = MpcQp::new(cfg.grid(), cfg.qp_settings(), presets::vecto40t());
        let mut worst = (0.0f64, 0.0f64);
        for (i, inst) in instances.iter().enumerate() {
            let c = qp
                .cross_check(inst, &road)
                .unwrap_or_else(|| panic!("instance {i}: no stage-wise optimum"));
            worst = (worst.0.max(c.objective_rel), worst.1.max(c.constraint));
            assert!(c.objective_rel <= 1e-6, "instance {i}: {c:?}");
            assert!(c.constraint <= 1e-6, "instance {i}: {c:?}");
        }
        eprintln!(
            "{} instances: worst objective difference {:.2e} relative, worst residual {:.2e}",
            instances.len(),
            worst.0,
            worst.1
        );
    }

    #[test]
    fn a_solver_reused_from_instance_to_instance_solves_each_as_a_fresh_one() {
        // The interior point keeps its work vectors between solves; each solve must overwrite
        // whatever it reads, so the plans of one solver that has solved the instances before
        // are those of a new solver per instance, to the last digit. The instances are taken in
        // reverse so that every solve follows a different one than in the closed loop.
        let road = two_hills();
        let instances = recorded_instances(&road);
        let cfg = MpcConfig::default();
        let p = presets::vecto40t();
        let mut reused = MpcQp::new(cfg.grid(), cfg.qp_settings(), p.clone());
        for (i, inst) in instances.iter().enumerate().rev() {
            let mut fresh = MpcQp::new(cfg.grid(), cfg.qp_settings(), p.clone());
            let (a, b) = (reused.solve(inst, &road), fresh.solve(inst, &road));
            assert_eq!(a.status, b.status, "instance {i}");
            assert_eq!(a.iterations, b.iterations, "instance {i}");
            assert_eq!(a.plan, b.plan, "instance {i}");
        }
    }

    /// The instance solved by the default path and by clarabel's full problem alone.
    fn default_and_clarabel(v0: f64, v_lead: f64, slack: f64) -> (QpResult, QpResult) {
        let (grid, settings, inst) = closing_in(v0, v_lead, slack);
        let road = RoadBuilder::new("flat", 10.0).flat(2000.0).build();
        let p = presets::vecto40t();
        let mut default = MpcQp::new(grid.clone(), settings.clone(), p.clone());
        let mut clarabel = MpcQp::new(grid, settings, p);
        clarabel.set_stagewise_first(false);
        clarabel.set_fast_first(false);
        (default.solve(&inst, &road), clarabel.solve(&inst, &road))
    }

    #[test]
    fn an_optimum_that_needs_the_slack_is_left_to_clarabel() {
        // As in `fast`: closing in at 7 m/s with the slack nearly free, the optimum cuts into
        // the minimum gap, which the stage form (hard gap) cannot: its minimum-gap multipliers
        // exceed the slack's weight, so the instance must go to clarabel, whose plan is returned.
        let (ours, reference) = default_and_clarabel(22.0, 15.0, 1e-2);
        assert!(ours.fallback, "the stage-wise optimum was accepted");
        let (a, b) = (ours.plan.expect("a plan"), reference.plan.expect("a plan"));
        assert!(
            b.max_slack_m > 1.0,
            "the optimum uses the slack: {}",
            b.max_slack_m
        );
        assert!((a.max_slack_m - b.max_slack_m).abs() < 1e-3);
    }

    #[test]
    fn a_minimum_gap_no_braking_can_keep_is_left_to_clarabel() {
        // Closing in at 20 m/s (25 against 5) from 24 m, the 12 m minimum gap is gone within a
        // second whatever the brakes do (at the 8 m/s^2 tyre limit the follower sheds 8 m/s per
        // second): the hard-gap problem is infeasible, so the interior point must not report an
        // optimum; clarabel's full problem plans through the slack at its default price.
        let (ours, reference) = default_and_clarabel(25.0, 5.0, MpcWeights::default().slack_lin);
        assert!(ours.fallback, "the stage-wise solver claimed an optimum");
        assert_eq!(ours.status, reference.status);
        let plan = ours.plan.expect("clarabel's plan");
        assert!(plan.max_slack_m > 1.0, "slack {}", plan.max_slack_m);
    }

    #[test]
    fn without_a_binding_gap_the_default_path_keeps_the_stagewise_optimum() {
        // Closing in at 2 m/s with the default slack price: the hard-gap optimum is the full
        // one, so the default path must not fall back (the fallback count is what the
        // benchmark reports), and its plan is clarabel's to the 10 N of the recorded-instance
        // comparison in `fast`.
        let (ours, reference) = default_and_clarabel(22.0, 20.0, MpcWeights::default().slack_lin);
        assert!(!ours.fallback);
        let (a, b) = (ours.plan.expect("a plan"), reference.plan.expect("a plan"));
        for (k, (x, y)) in a.brake_n.iter().zip(&b.brake_n).enumerate() {
            assert!((x - y).abs() < 10.0, "step {k}: brake {x} vs {y} N");
        }
    }
}
