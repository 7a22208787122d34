//! A primal-dual interior-point method for stage-wise QPs with box bounds, whose Newton systems
//! are solved by a Riccati recursion over the stages (Rao, Wright & Rawlings 1998, "Application
//! of interior-point methods to model predictive control"; Mehrotra's predictor-corrector).
//!
//! The problem, for stages k = 0..N-1 with the state `x_0` given:
//!
//! `min sum_k 1/2 u_k' R_k u_k + u_k' S_k x_k + r_k' u_k + 1/2 x_{k+1}' Q_k x_{k+1} + q_k' x_{k+1}`
//! `s.t. x_{k+1} = A_k x_k + B_k u_k + c_k,  u_lo <= u_k <= u_hi,  x_lo <= x_{k+1} <= x_hi`
//!
//! (infinite bounds are absent). Eliminating the bounds' slacks and multipliers from a Newton
//! step leaves an equality-constrained QP of the same stage form, with the barrier's diagonal
//! added to `R_k` and `Q_k`; its Riccati recursion costs O(N (NX + NU)^3) instead of a sparse
//! LDL factorisation of the whole KKT matrix, and the corrector reuses the factorisation.

use nalgebra::{SMatrix, SVector};

/// Fraction of the step to the boundary taken (keeps the iterate strictly interior).
const STEP_TO_BOUNDARY: f64 = 0.995;

/// One stage's data (see the module docs).
#[derive(Debug, Clone)]
pub(super) struct StageData<const NX: usize, const NU: usize> {
    pub(super) a: SMatrix<f64, NX, NX>,
    pub(super) b: SMatrix<f64, NX, NU>,
    pub(super) c: SVector<f64, NX>,
    pub(super) r_mat: SMatrix<f64, NU, NU>,
    pub(super) s_mat: SMatrix<f64, NU, NX>,
    pub(super) r_vec: SVector<f64, NU>,
    pub(super) q_mat: SMatrix<f64, NX, NX>,
    pub(super) q_vec: SVector<f64, NX>,
    pub(super) u_lo: SVector<f64, NU>,
    pub(super) u_hi: SVector<f64, NU>,
    pub(super) x_lo: SVector<f64, NX>,
    pub(super) x_hi: SVector<f64, NX>,
}

impl<const NX: usize, const NU: usize> StageData<NX, NU> {
    /// A stage with no cost, no dynamics and no bounds, to be filled in.
    pub(super) fn empty() -> Self {
        StageData {
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            c: SVector::zeros(),
            r_mat: SMatrix::zeros(),
            s_mat: SMatrix::zeros(),
            r_vec: SVector::zeros(),
            q_mat: SMatrix::zeros(),
            q_vec: SVector::zeros(),
            u_lo: SVector::repeat(f64::NEG_INFINITY),
            u_hi: SVector::repeat(f64::INFINITY),
            x_lo: SVector::repeat(f64::NEG_INFINITY),
            x_hi: SVector::repeat(f64::INFINITY),
        }
    }
}

/// Slacks and multipliers of one vector's lower and upper bounds (0 where a bound is absent).
#[derive(Debug, Clone, Copy)]
pub(super) struct BoundDuals<const D: usize> {
    pub(super) s_lo: SVector<f64, D>,
    pub(super) z_lo: SVector<f64, D>,
    pub(super) s_hi: SVector<f64, D>,
    pub(super) z_hi: SVector<f64, D>,
}

impl<const D: usize> BoundDuals<D> {
    fn zeros() -> Self {
        BoundDuals {
            s_lo: SVector::zeros(),
            z_lo: SVector::zeros(),
            s_hi: SVector::zeros(),
            z_hi: SVector::zeros(),
        }
    }
}

/// A primal-dual point: per stage `u_k`, `x_{k+1}`, the dynamics' multiplier and the bounds'.
#[derive(Debug, Clone)]
pub(super) struct Point<const NX: usize, const NU: usize> {
    pub(super) u: Vec<SVector<f64, NU>>,
    pub(super) x: Vec<SVector<f64, NX>>,
    nu: Vec<SVector<f64, NX>>,
    pub(super) du: Vec<BoundDuals<NU>>,
    pub(super) dx: Vec<BoundDuals<NX>>,
}

impl<const NX: usize, const NU: usize> Point<NX, NU> {
    fn zeros(n: usize) -> Self {
        Point {
            u: vec![SVector::zeros(); n],
            x: vec![SVector::zeros(); n],
            nu: vec![SVector::zeros(); n],
            du: vec![BoundDuals::zeros(); n],
            dx: vec![BoundDuals::zeros(); n],
        }
    }

    /// `n` stages, keeping the capacity (the values are overwritten before they are read).
    fn resize(&mut self, n: usize) {
        self.u.resize(n, SVector::zeros());
        self.x.resize(n, SVector::zeros());
        self.nu.resize(n, SVector::zeros());
        self.du.resize(n, BoundDuals::zeros());
        self.dx.resize(n, BoundDuals::zeros());
    }
}

/// How the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum IpmStatus {
    Solved,
    MaxIterations,
    /// A Newton matrix lost positive definiteness or an iterate became non-finite.
    NumericalError,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct IpmSettings {
    pub(super) max_iter: u32,
    /// Relative tolerance on the residuals and on the duality gap.
    pub(super) tolerance: f64,
}

/// Per stage: the factorisation of one Newton matrix, reused by the corrector.
struct Factor<const NX: usize, const NU: usize> {
    /// Cost-to-go Hessian at node k + 1.
    p_next: SMatrix<f64, NX, NX>,
    /// Cholesky factor of `R + D_u + B' P B`.
    ruu: nalgebra::Cholesky<f64, nalgebra::Const<NU>>,
    /// Feedback `du = K dx + kk`.
    k_gain: SMatrix<f64, NU, NX>,
}

/// The right-hand side of one Newton system and its solution.
struct Direction<const NX: usize, const NU: usize> {
    fu: Vec<SVector<f64, NU>>,
    fx: Vec<SVector<f64, NX>>,
    /// Dynamics offset of the direction: `dx_{k+1} = A dx_k + B du_k + e_k`.
    e: Vec<SVector<f64, NX>>,
    step: Point<NX, NU>,
}

impl<const NX: usize, const NU: usize> Direction<NX, NU> {
    fn zeros(n: usize) -> Self {
        Direction {
            fu: vec![SVector::zeros(); n],
            fx: vec![SVector::zeros(); n],
            e: vec![SVector::zeros(); n],
            step: Point::zeros(n),
        }
    }

    fn resize(&mut self, n: usize) {
        self.fu.resize(n, SVector::zeros());
        self.fx.resize(n, SVector::zeros());
        self.e.resize(n, SVector::zeros());
        self.step.resize(n);
    }
}

/// What one solve works in, kept between solves so that a solve allocates nothing but its
/// result (every element is written before it is read).
struct Work<const NX: usize, const NU: usize> {
    bounds: Vec<StageBounds<NX, NU>>,
    pt: Point<NX, NU>,
    dir: Direction<NX, NU>,
    dir_aff: Direction<NX, NU>,
    factors: Vec<Factor<NX, NU>>,
    res: Residuals<NX, NU>,
    /// Barrier diagonals per stage.
    du: Vec<SVector<f64, NU>>,
    dxd: Vec<SVector<f64, NX>>,
    /// Per stage the bound sides' residuals of the last Newton right-hand side.
    sides: Vec<StageSides<NX, NU>>,
}

/// The interior-point solver.
pub(super) struct RiccatiIpm<const NX: usize, const NU: usize> {
    settings: IpmSettings,
    work: Work<NX, NU>,
}

/// The outcome of a solve.
pub(super) struct IpmResult<const NX: usize, const NU: usize> {
    pub(super) status: IpmStatus,
    pub(super) iterations: u32,
    pub(super) point: Point<NX, NU>,
}

/// One vector's bounds with the absent ones as 0 and their presence as 1 / 0, so that the
/// iteration needs no branches: an absent bound keeps slack 1 and multiplier 0, which adds
/// nothing to the barrier or the duality gap.
#[derive(Debug, Clone, Copy)]
struct Bounds<const D: usize> {
    lo: SVector<f64, D>,
    hi: SVector<f64, D>,
    has_lo: SVector<f64, D>,
    has_hi: SVector<f64, D>,
}

impl<const D: usize> Bounds<D> {
    fn new(lo: &SVector<f64, D>, hi: &SVector<f64, D>) -> Self {
        let present = |v: &SVector<f64, D>| v.map(|x| if x.is_finite() { 1.0 } else { 0.0 });
        let clean = |v: &SVector<f64, D>| v.map(|x| if x.is_finite() { x } else { 0.0 });
        Bounds {
            lo: clean(lo),
            hi: clean(hi),
            has_lo: present(lo),
            has_hi: present(hi),
        }
    }

    fn count(&self) -> f64 {
        self.has_lo.sum() + self.has_hi.sum()
    }

    /// Slacks (distances to the present bounds, shifted by `shift_s`) and multipliers (their
    /// negatives shifted by `shift_z`) of a start point `y`.
    fn start(&self, y: &SVector<f64, D>, shift_s: f64, shift_z: f64) -> BoundDuals<D> {
        let (d_lo, d_hi) = (y - self.lo, self.hi - y);
        let one = SVector::repeat(1.0);
        let pick = |present: &SVector<f64, D>, v: SVector<f64, D>, absent: &SVector<f64, D>| {
            v.component_mul(present) + absent.component_mul(&(one - present))
        };
        let zero = SVector::zeros();
        BoundDuals {
            s_lo: pick(&self.has_lo, d_lo.add_scalar(shift_s), &one),
            z_lo: pick(&self.has_lo, (-d_lo).add_scalar(shift_z), &zero),
            s_hi: pick(&self.has_hi, d_hi.add_scalar(shift_s), &one),
            z_hi: pick(&self.has_hi, (-d_hi).add_scalar(shift_z), &zero),
        }
    }

    /// Smallest and largest distance of `y` to a present bound.
    fn distances(&self, y: &SVector<f64, D>, range: &mut (f64, f64)) {
        for i in 0..D {
            for (present, d) in [
                (self.has_lo[i], y[i] - self.lo[i]),
                (self.has_hi[i], self.hi[i] - y[i]),
            ] {
                if present > 0.0 {
                    range.0 = range.0.min(d);
                    range.1 = range.1.max(d);
                }
            }
        }
    }
}

/// Per stage: the bounds of `u_k` and of `x_{k+1}`.
#[derive(Clone, Copy)]
struct StageBounds<const NX: usize, const NU: usize> {
    u: Bounds<NU>,
    x: Bounds<NX>,
}

/// The barrier's diagonal `z / s` (absent bounds: 0 / 1).
fn barrier<const D: usize>(d: &BoundDuals<D>) -> SVector<f64, D> {
    d.z_lo.component_div(&d.s_lo) + d.z_hi.component_div(&d.s_hi)
}

/// The largest step in (0, t] keeping `v + step dv >= 0`.
fn max_step<const D: usize>(v: &SVector<f64, D>, dv: &SVector<f64, D>, t: f64) -> f64 {
    // Iterators, not indices: no bounds checks in the innermost loop of the step.
    v.iter()
        .zip(dv.iter())
        .fold(t, |t, (&v, &dv)| if dv < 0.0 { t.min(-v / dv) } else { t })
}

/// One bound side's primal residual `lo - y + s` or `y - hi + s` and complementarity target
/// `r_c = s z - sigma mu (+ ds_aff dz_aff)`.
#[derive(Clone, Copy)]
struct SideResidual<const D: usize> {
    r: SVector<f64, D>,
    rc: SVector<f64, D>,
}

impl<const D: usize> SideResidual<D> {
    fn zeros() -> Self {
        SideResidual {
            r: SVector::zeros(),
            rc: SVector::zeros(),
        }
    }
}

/// One stage's four bound sides: `u` lower and upper, `x` lower and upper.
#[derive(Clone, Copy)]
struct StageSides<const NX: usize, const NU: usize> {
    u_lo: SideResidual<NU>,
    u_hi: SideResidual<NU>,
    x_lo: SideResidual<NX>,
    x_hi: SideResidual<NX>,
}

impl<const NX: usize, const NU: usize> StageSides<NX, NU> {
    fn zeros() -> Self {
        StageSides {
            u_lo: SideResidual::zeros(),
            u_hi: SideResidual::zeros(),
            x_lo: SideResidual::zeros(),
            x_hi: SideResidual::zeros(),
        }
    }
}

impl<const NX: usize, const NU: usize> RiccatiIpm<NX, NU> {
    pub(super) fn new(settings: IpmSettings) -> Self {
        RiccatiIpm {
            settings,
            work: Work {
                bounds: Vec::new(),
                pt: Point::zeros(0),
                dir: Direction::zeros(0),
                dir_aff: Direction::zeros(0),
                factors: Vec::new(),
                res: Residuals::zeros(0),
                du: Vec::new(),
                dxd: Vec::new(),
                sides: Vec::new(),
            },
        }
    }

    /// Solves the stage-wise QP from `x0`.
    pub(super) fn solve(
        &mut self,
        x0: &SVector<f64, NX>,
        st: &[StageData<NX, NU>],
    ) -> IpmResult<NX, NU> {
        let n = st.len();
        let Work {
            bounds,
            pt,
            dir,
            dir_aff,
            factors,
            res,
            du,
            dxd,
            sides,
        } = &mut self.work;
        bounds.clear();
        bounds.extend(st.iter().map(|s| StageBounds {
            u: Bounds::new(&s.u_lo, &s.u_hi),
            x: Bounds::new(&s.x_lo, &s.x_hi),
        }));
        pt.resize(n);
        dir.resize(n);
        dir_aff.resize(n);
        res.resize(n);
        du.resize(n, SVector::zeros());
        dxd.resize(n, SVector::zeros());
        sides.resize(n, StageSides::zeros());
        // Start: the equality-constrained QP with a unit quadratic penalty pulling every bounded
        // variable to its bounds' centre, then slacks and multipliers shifted to be positive
        // (Vandenberghe's start for cone QPs).
        {
            for (k, (s, b)) in st.iter().zip(bounds.iter()).enumerate() {
                du[k] = b.u.has_lo + b.u.has_hi;
                dxd[k] = b.x.has_lo + b.x.has_hi;
                dir.fu[k] = s.r_vec - b.u.lo - b.u.hi;
                dir.fx[k] = s.q_vec - b.x.lo - b.x.hi;
                dir.e[k] = s.c;
            }
            if !factorize(st, du, dxd, factors) {
                return fail(IpmStatus::NumericalError, 0, pt);
            }
            solve_linear(st, factors, x0, dir);
            pt.u.clone_from(&dir.step.u);
            pt.x.clone_from(&dir.step.x);
            pt.nu.clone_from(&dir.step.nu);
            let mut range = (f64::INFINITY, f64::NEG_INFINITY);
            for (k, b) in bounds.iter().enumerate() {
                b.u.distances(&pt.u[k], &mut range);
                b.x.distances(&pt.x[k], &mut range);
            }
            let shift_s = 1.0 - range.0.min(0.0);
            let shift_z = 1.0 + range.1.max(0.0);
            for (k, b) in bounds.iter().enumerate() {
                pt.du[k] = b.u.start(&pt.u[k], shift_s, shift_z);
                pt.dx[k] = b.x.start(&pt.x[k], shift_s, shift_z);
            }
        }
        let m: f64 = bounds
            .iter()
            .map(|b| b.u.count() + b.x.count())
            .sum::<f64>()
            .max(1.0);
        let tol = self.settings.tolerance;
        let scale_q = st
            .iter()
            .map(|s| s.r_vec.amax().max(s.q_vec.amax()))
            .fold(1.0, f64::max);
        for iter in 0..self.settings.max_iter {
            residuals(st, bounds, x0, pt, res);
            let gap = complementarity(pt, None, 0.0);
            let mu = gap / m;
            if !(mu.is_finite() && res.primal.is_finite() && res.dual.is_finite()) {
                return fail(IpmStatus::NumericalError, iter, pt);
            }
            if res.primal <= tol * (1.0 + res.primal_scale)
                && res.dual <= tol * (1.0 + scale_q)
                && gap <= tol * objective(st, x0, pt).abs().max(1.0)
            {
                return fail(IpmStatus::Solved, iter, pt);
            }
            // Factorise the Newton matrix once for the predictor and the corrector.
            for k in 0..n {
                du[k] = barrier(&pt.du[k]);
                dxd[k] = barrier(&pt.dx[k]);
            }
            if !factorize(st, du, dxd, factors) {
                return fail(IpmStatus::NumericalError, iter, pt);
            }
            // Predictor (affine scaling).
            newton(st, bounds, factors, pt, res, None, 0.0, dir_aff, sides);
            let alpha_aff = step_length(pt, &dir_aff.step);
            let gap_aff = complementarity(pt, Some(&dir_aff.step), alpha_aff);
            let sigma = (gap_aff / gap).clamp(0.0, 1.0).powi(3);
            // Corrector: centring plus the second-order term of the affine step.
            newton(
                st,
                bounds,
                factors,
                pt,
                res,
                Some(&dir_aff.step),
                sigma * mu,
                dir,
                sides,
            );
            let alpha = (STEP_TO_BOUNDARY * step_length(pt, &dir.step)).min(1.0);
            apply(pt, &dir.step, alpha);
        }
        fail(IpmStatus::MaxIterations, self.settings.max_iter, pt)
    }
}

fn fail<const NX: usize, const NU: usize>(
    status: IpmStatus,
    iterations: u32,
    point: &Point<NX, NU>,
) -> IpmResult<NX, NU> {
    IpmResult {
        status,
        iterations,
        point: point.clone(),
    }
}

/// The state at node k (x_0 given).
fn state<'a, const NX: usize, const NU: usize>(
    x0: &'a SVector<f64, NX>,
    pt: &'a Point<NX, NU>,
    k: usize,
) -> &'a SVector<f64, NX> {
    if k == 0 {
        x0
    } else {
        &pt.x[k - 1]
    }
}

struct Residuals<const NX: usize, const NU: usize> {
    /// Stationarity per stage, for `u_k` and `x_{k+1}`.
    ru: Vec<SVector<f64, NU>>,
    rx: Vec<SVector<f64, NX>>,
    /// Dynamics `x_{k+1} - A x_k - B u_k - c`.
    re: Vec<SVector<f64, NX>>,
    /// Bounds `lo - y + s_lo` and `y - hi + s_hi` (0 where absent).
    u_lo: Vec<SVector<f64, NU>>,
    u_hi: Vec<SVector<f64, NU>>,
    x_lo: Vec<SVector<f64, NX>>,
    x_hi: Vec<SVector<f64, NX>>,
    primal: f64,
    primal_scale: f64,
    dual: f64,
}

impl<const NX: usize, const NU: usize> Residuals<NX, NU> {
    fn zeros(n: usize) -> Self {
        let mut r = Residuals {
            ru: Vec::new(),
            rx: Vec::new(),
            re: Vec::new(),
            u_lo: Vec::new(),
            u_hi: Vec::new(),
            x_lo: Vec::new(),
            x_hi: Vec::new(),
            primal: 0.0,
            primal_scale: 0.0,
            dual: 0.0,
        };
        r.resize(n);
        r
    }

    fn resize(&mut self, n: usize) {
        self.ru.resize(n, SVector::zeros());
        self.u_lo.resize(n, SVector::zeros());
        self.u_hi.resize(n, SVector::zeros());
        for v in [&mut self.rx, &mut self.re, &mut self.x_lo, &mut self.x_hi] {
            v.resize(n, SVector::zeros());
        }
    }
}

fn residuals<const NX: usize, const NU: usize>(
    st: &[StageData<NX, NU>],
    bounds: &[StageBounds<NX, NU>],
    x0: &SVector<f64, NX>,
    pt: &Point<NX, NU>,
    r: &mut Residuals<NX, NU>,
) {
    r.primal = 0.0;
    r.primal_scale = 0.0;
    r.dual = 0.0;
    for (k, (s, b)) in st.iter().zip(bounds).enumerate() {
        let xk = state(x0, pt, k);
        let (u, x, d, e) = (&pt.u[k], &pt.x[k], &pt.du[k], &pt.dx[k]);
        let ru =
            s.r_mat * u + s.s_mat * xk + s.r_vec - s.b.transpose() * pt.nu[k] + d.z_hi - d.z_lo;
        let mut rx = s.q_mat * x + s.q_vec + pt.nu[k] + e.z_hi - e.z_lo;
        if let Some(next) = st.get(k + 1) {
            rx += next.s_mat.transpose() * pt.u[k + 1] - next.a.transpose() * pt.nu[k + 1];
        }
        let re = x - s.a * xk - s.b * u - s.c;
        let u_lo = (b.u.lo - u + d.s_lo).component_mul(&b.u.has_lo);
        let u_hi = (u - b.u.hi + d.s_hi).component_mul(&b.u.has_hi);
        let x_lo = (b.x.lo - x + e.s_lo).component_mul(&b.x.has_lo);
        let x_hi = (x - b.x.hi + e.s_hi).component_mul(&b.x.has_hi);
        r.primal = r
            .primal
            .max(re.amax())
            .max(u_lo.amax())
            .max(u_hi.amax())
            .max(x_lo.amax())
            .max(x_hi.amax());
        r.primal_scale = r.primal_scale.max(s.c.amax()).max(x.amax()).max(u.amax());
        r.dual = r.dual.max(ru.amax()).max(rx.amax());
        r.ru[k] = ru;
        r.rx[k] = rx;
        r.re[k] = re;
        r.u_lo[k] = u_lo;
        r.u_hi[k] = u_hi;
        r.x_lo[k] = x_lo;
        r.x_hi[k] = x_hi;
    }
}

/// `sum s z` at `pt + t step` (absent bounds contribute 0: their multiplier is 0).
fn complementarity<const NX: usize, const NU: usize>(
    pt: &Point<NX, NU>,
    step: Option<&Point<NX, NU>>,
    t: f64,
) -> f64 {
    fn side<const D: usize>(d: &BoundDuals<D>, dd: Option<&BoundDuals<D>>, t: f64) -> f64 {
        match dd {
            None => d.s_lo.dot(&d.z_lo) + d.s_hi.dot(&d.z_hi),
            Some(dd) => {
                (d.s_lo + dd.s_lo * t).dot(&(d.z_lo + dd.z_lo * t))
                    + (d.s_hi + dd.s_hi * t).dot(&(d.z_hi + dd.z_hi * t))
            }
        }
    }
    (0..pt.u.len())
        .map(|k| {
            side(&pt.du[k], step.map(|s| &s.du[k]), t) + side(&pt.dx[k], step.map(|s| &s.dx[k]), t)
        })
        .sum()
}

/// The objective at `pt` (without constants).
pub(super) fn objective<const NX: usize, const NU: usize>(
    st: &[StageData<NX, NU>],
    x0: &SVector<f64, NX>,
    pt: &Point<NX, NU>,
) -> f64 {
    st.iter()
        .enumerate()
        .map(|(k, s)| {
            let (u, x) = (&pt.u[k], &pt.x[k]);
            0.5 * u.dot(&(s.r_mat * u))
                + u.dot(&(s.s_mat * state(x0, pt, k)))
                + s.r_vec.dot(u)
                + 0.5 * x.dot(&(s.q_mat * x))
                + s.q_vec.dot(x)
        })
        .sum()
}

/// Backward Riccati pass for the Hessian part of the Newton matrix with barrier diagonals
/// `du`, `dx`. False when a stage's input Hessian is not positive definite. The factors are
/// in the order computed, stage N - 1 first (see [`factor`]).
fn factorize<const NX: usize, const NU: usize>(
    st: &[StageData<NX, NU>],
    du: &[SVector<f64, NU>],
    dx: &[SVector<f64, NX>],
    out: &mut Vec<Factor<NX, NU>>,
) -> bool {
    let n = st.len();
    out.clear();
    // P at node N: the last stage's state cost.
    let mut p = st[n - 1].q_mat + SMatrix::from_diagonal(&dx[n - 1]);
    for k in (0..n).rev() {
        let s = &st[k];
        let bp = s.b.transpose() * p;
        let ruu = s.r_mat + SMatrix::from_diagonal(&du[k]) + bp * s.b;
        let sux = s.s_mat + bp * s.a;
        let Some(chol) = ruu.cholesky() else {
            return false;
        };
        let k_gain = -chol.solve(&sux);
        let mut p_k = s.a.transpose() * p * s.a + sux.transpose() * k_gain;
        if k > 0 {
            p_k += st[k - 1].q_mat + SMatrix::from_diagonal(&dx[k - 1]);
        }
        // Symmetrise against round-off.
        p_k = 0.5 * (p_k + p_k.transpose());
        out.push(Factor {
            p_next: p,
            ruu: chol,
            k_gain,
        });
        p = p_k;
    }
    true
}

/// Stage k's factor in the output of [`factorize`].
fn factor<const NX: usize, const NU: usize>(f: &[Factor<NX, NU>], k: usize) -> &Factor<NX, NU> {
    &f[f.len() - 1 - k]
}

/// Forward-backward solve of the equality-constrained stage QP with linear terms `fu`, `fx`
/// and dynamics offsets `e`, from `x_init` (the given state for the start point, 0 for a
/// Newton step). Writes `u`, `x` and the dynamics multipliers into `dir.step`.
fn solve_linear<const NX: usize, const NU: usize>(
    st: &[StageData<NX, NU>],
    f: &[Factor<NX, NU>],
    x_init: &SVector<f64, NX>,
    dir: &mut Direction<NX, NU>,
) {
    let n = st.len();
    // Backward: the linear part of the cost-to-go at node k + 1 (kept in `step.nu` until the
    // forward pass turns it into the multiplier) and the feed-forward (kept in `step.u`).
    let mut p_lin = dir.fx[n - 1];
    for k in (0..n).rev() {
        let (s, fk) = (&st[k], factor(f, k));
        dir.step.nu[k] = p_lin;
        let pb = fk.p_next * dir.e[k] + p_lin;
        let ru = dir.fu[k] + s.b.transpose() * pb;
        dir.step.u[k] = -fk.ruu.solve(&ru);
        let mut p_k = s.a.transpose() * pb + fk.k_gain.transpose() * ru;
        if k > 0 {
            p_k += dir.fx[k - 1];
        }
        p_lin = p_k;
    }
    // Forward.
    let mut x = *x_init;
    for (k, s) in st.iter().enumerate() {
        let fk = factor(f, k);
        let u = fk.k_gain * x + dir.step.u[k];
        let x_next = s.a * x + s.b * u + dir.e[k];
        dir.step.u[k] = u;
        dir.step.x[k] = x_next;
        dir.step.nu[k] = -(fk.p_next * x_next + dir.step.nu[k]);
        x = x_next;
    }
}

/// One bound side's contribution `S^-1 (Z r - r_c)` to the reduced right-hand side, and its
/// residuals for the recovery of the slack and multiplier steps.
fn side_rhs<const D: usize>(
    s: &SVector<f64, D>,
    z: &SVector<f64, D>,
    r: &SVector<f64, D>,
    present: &SVector<f64, D>,
    affine: Option<(&SVector<f64, D>, &SVector<f64, D>)>,
    target: f64,
) -> (SVector<f64, D>, SideResidual<D>) {
    let mut rc = s.component_mul(z).add_scalar(-target);
    if let Some((ds, dz)) = affine {
        rc += ds.component_mul(dz);
    }
    let rc = rc.component_mul(present);
    let term = (z.component_mul(r) - rc).component_div(s);
    (term, SideResidual { r: *r, rc })
}

/// Slack and multiplier steps of one vector's bounds from its primal step `dy`:
/// upper `ds = -r - dy`, lower `ds = -r + dy`, and `dz = (-r_c - z ds) / s`.
fn recover<const D: usize>(
    d: &BoundDuals<D>,
    dy: &SVector<f64, D>,
    lo: &SideResidual<D>,
    hi: &SideResidual<D>,
    b: &Bounds<D>,
) -> BoundDuals<D> {
    let ds_hi = (-hi.r - dy).component_mul(&b.has_hi);
    let ds_lo = (-lo.r + dy).component_mul(&b.has_lo);
    BoundDuals {
        s_lo: ds_lo,
        z_lo: (-lo.rc - d.z_lo.component_mul(&ds_lo)).component_div(&d.s_lo),
        s_hi: ds_hi,
        z_hi: (-hi.rc - d.z_hi.component_mul(&ds_hi)).component_div(&d.s_hi),
    }
}

/// One Newton direction at `pt` with complementarity target `s z - target (+ ds_aff dz_aff)`.
#[allow(clippy::too_many_arguments)]
fn newton<const NX: usize, const NU: usize>(
    st: &[StageData<NX, NU>],
    bounds: &[StageBounds<NX, NU>],
    f: &[Factor<NX, NU>],
    pt: &Point<NX, NU>,
    res: &Residuals<NX, NU>,
    affine: Option<&Point<NX, NU>>,
    target: f64,
    dir: &mut Direction<NX, NU>,
    sides: &mut [StageSides<NX, NU>],
) {
    for (k, b) in bounds.iter().enumerate() {
        let (d, e) = (&pt.du[k], &pt.dx[k]);
        let (ad, ae) = (affine.map(|a| &a.du[k]), affine.map(|a| &a.dx[k]));
        let (ul, ulo) = side_rhs(
            &d.s_lo,
            &d.z_lo,
            &res.u_lo[k],
            &b.u.has_lo,
            ad.map(|a| (&a.s_lo, &a.z_lo)),
            target,
        );
        let (uh, uhi) = side_rhs(
            &d.s_hi,
            &d.z_hi,
            &res.u_hi[k],
            &b.u.has_hi,
            ad.map(|a| (&a.s_hi, &a.z_hi)),
            target,
        );
        let (xl, xlo) = side_rhs(
            &e.s_lo,
            &e.z_lo,
            &res.x_lo[k],
            &b.x.has_lo,
            ae.map(|a| (&a.s_lo, &a.z_lo)),
            target,
        );
        let (xh, xhi) = side_rhs(
            &e.s_hi,
            &e.z_hi,
            &res.x_hi[k],
            &b.x.has_hi,
            ae.map(|a| (&a.s_hi, &a.z_hi)),
            target,
        );
        // Upper bounds enter with +, lower with -.
        dir.fu[k] = res.ru[k] + uh - ul;
        dir.fx[k] = res.rx[k] + xh - xl;
        dir.e[k] = -res.re[k];
        sides[k] = StageSides {
            u_lo: ulo,
            u_hi: uhi,
            x_lo: xlo,
            x_hi: xhi,
        };
    }
    solve_linear(st, f, &SVector::zeros(), dir);
    for (k, b) in bounds.iter().enumerate() {
        let sd = &sides[k];
        dir.step.du[k] = recover(&pt.du[k], &dir.step.u[k], &sd.u_lo, &sd.u_hi, &b.u);
        dir.step.dx[k] = recover(&pt.dx[k], &dir.step.x[k], &sd.x_lo, &sd.x_hi, &b.x);
    }
}

/// The largest step in (0, 1] keeping every slack and multiplier non-negative.
fn step_length<const NX: usize, const NU: usize>(pt: &Point<NX, NU>, step: &Point<NX, NU>) -> f64 {
    fn side<const D: usize>(d: &BoundDuals<D>, dd: &BoundDuals<D>, mut t: f64) -> f64 {
        t = max_step(&d.s_lo, &dd.s_lo, t);
        t = max_step(&d.z_lo, &dd.z_lo, t);
        t = max_step(&d.s_hi, &dd.s_hi, t);
        max_step(&d.z_hi, &dd.z_hi, t)
    }
    let mut t = 1.0;
    for k in 0..pt.u.len() {
        t = side(&pt.du[k], &step.du[k], t);
        t = side(&pt.dx[k], &step.dx[k], t);
    }
    t
}

fn apply<const NX: usize, const NU: usize>(pt: &mut Point<NX, NU>, step: &Point<NX, NU>, t: f64) {
    fn side<const D: usize>(d: &mut BoundDuals<D>, dd: &BoundDuals<D>, t: f64) {
        d.s_lo += dd.s_lo * t;
        d.z_lo += dd.z_lo * t;
        d.s_hi += dd.s_hi * t;
        d.z_hi += dd.z_hi * t;
    }
    for k in 0..pt.u.len() {
        pt.u[k] += step.u[k] * t;
        pt.x[k] += step.x[k] * t;
        pt.nu[k] += step.nu[k] * t;
        side(&mut pt.du[k], &step.du[k], t);
        side(&mut pt.dx[k], &step.dx[k], t);
    }
}
