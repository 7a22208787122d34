//! The clarabel glue: persistent solvers whose sparsity patterns are built once.
//!
//!
//! The sparsity patterns of `P` and `A` are built once per problem; later instances only
//! overwrite numbers (`update_P`, `update_A`, `update_q`, `update_b`; `P` moves with the fuel
//! map's price per stage, see `qp::fuel_price`), so clarabel keeps its
//! equilibration, its KKT structure and the symbolic (AMD) factorisation. Clarabel 0.10 is an
//! interior-point solver without a warm start from a previous primal-dual point, so there is none.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SupportedConeT, ZeroConeT,
};

use super::problem::{Assembled, Layout};
use super::{QpSettings, QpStatus};

/// A fixed sparsity pattern: triplets in a fixed order mapped to CSC slots.
#[derive(Debug, Clone)]
struct Pattern {
    rows: usize,
    cols: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    /// CSC slot of every triplet, in triplet order (duplicates share a slot and are summed).
    slot: Vec<usize>,
}

impl Pattern {
    fn new(rows: usize, cols: usize, ij: &[(usize, usize)]) -> Pattern {
        let mut keys: Vec<(usize, usize)> = ij.iter().map(|&(i, j)| (j, i)).collect();
        keys.sort_unstable();
        keys.dedup();
        let mut colptr = vec![0usize; cols + 1];
        for &(j, _) in &keys {
            colptr[j + 1] += 1;
        }
        for j in 0..cols {
            colptr[j + 1] += colptr[j];
        }
        let rowval = keys.iter().map(|&(_, i)| i).collect();
        let slot = ij
            .iter()
            .map(|&(i, j)| keys.binary_search(&(j, i)).unwrap_or(0))
            .collect();
        Pattern {
            rows,
            cols,
            colptr,
            rowval,
            slot,
        }
    }

    fn values(&self, vals: &[f64]) -> Vec<f64> {
        let mut nz = vec![0.0; self.rowval.len()];
        for (&s, &v) in self.slot.iter().zip(vals) {
            nz[s] += v;
        }
        nz
    }

    fn matrix(&self, vals: &[f64]) -> CscMatrix<f64> {
        CscMatrix::new(
            self.rows,
            self.cols,
            self.colptr.clone(),
            self.rowval.clone(),
            self.values(vals),
        )
    }
}

/// Primal solution and the multipliers of the rows (clarabel's `z`, unscaled).
#[derive(Default)]
pub(super) struct Solution {
    pub(super) x: Vec<f64>,
    pub(super) z: Vec<f64>,
}

/// A persistent clarabel solver for one layout, with the sparsity patterns it was built on.
pub(super) struct Persistent {
    p_pattern: Option<Pattern>,
    a_pattern: Option<Pattern>,
    cones: Vec<SupportedConeT<f64>>,
    pub(super) solver: Option<DefaultSolver<f64>>,
}

impl Persistent {
    pub(super) fn new(n: usize, layout: Layout) -> Persistent {
        Persistent {
            p_pattern: None,
            a_pattern: None,
            cones: vec![ZeroConeT(2 * n), NonnegativeConeT(layout.ni() * n)],
            solver: None,
        }
    }
}

/// Updates the persistent solver with new data (or builds it on the first call, or when the
/// pattern does not match) and solves.
pub(super) fn solve_assembled(
    ps: &mut Persistent,
    settings: &QpSettings,
    nx: usize,
    asm: &Assembled,
) -> (QpStatus, u32, Solution) {
    let updated = match (&mut ps.solver, &ps.a_pattern, &ps.p_pattern) {
        (Some(solver), Some(ap), Some(pp))
            if ap.slot.len() == asm.a.v.len() && pp.slot.len() == asm.p.v.len() =>
        {
            let a_nz = ap.values(&asm.a.v);
            let p_nz = pp.values(&asm.p.v);
            solver.update_P(&p_nz).is_ok()
                && solver.update_A(&a_nz).is_ok()
                && solver.update_q(&asm.q).is_ok()
                && solver.update_b(&asm.b).is_ok()
        }
        _ => false,
    };
    if !updated {
        let pp = Pattern::new(nx, nx, &asm.p.ij);
        let ap = Pattern::new(asm.b.len(), nx, &asm.a.ij);
        let pm = pp.matrix(&asm.p.v);
        let am = ap.matrix(&asm.a.v);
        ps.solver = Some(DefaultSolver::new(
            &pm,
            &asm.q,
            &am,
            &asm.b,
            &ps.cones,
            clarabel_settings(settings),
        ));
        ps.p_pattern = Some(pp);
        ps.a_pattern = Some(ap);
    }
    let Some(solver) = ps.solver.as_mut() else {
        return (QpStatus::NumericalError, 0, Solution::default());
    };
    solver.solve();
    let sol = &solver.solution;
    (
        QpStatus::from_clarabel(sol.status),
        sol.iterations,
        Solution {
            x: sol.x.clone(),
            z: sol.z.clone(),
        },
    )
}

fn clarabel_settings(settings: &QpSettings) -> DefaultSettings<f64> {
    let tol = settings.tolerance;
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(settings.max_iter)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol.max(1e-6))
        .iterative_refinement_enable(settings.refine_kkt)
        .build()
        .unwrap_or_default()
}
