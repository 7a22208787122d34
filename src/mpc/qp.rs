//! The follower's quadratic program, solved with clarabel.
//!
//! Time grid `tau_0 = 0 < tau_1 < ... < tau_N` with steps `h_k` (uniform, or fine steps first and
//! coarse steps later, see [`Grid`]). Per interval `k` the decision variables are, in this order,
//!
//! | slot | variable | unit |
//! |---|---|---|
//! | 0 | traction force `Fp_k >= 0` (costs fuel) | kN |
//! | 1 | retarding force `B_k >= 0`: engine drag first (torque between coast torque and 0 burns no fuel), then retarder and service brake | kN |
//! | 2 | speed at the end of the interval `v_{k+1}` | m/s |
//! | 3 | position error at the end of the interval `z_{k+1} = p_{k+1} - c_{k+1}` | m |
//! | 4 | slack of the minimum gap at `tau_{k+1}`, `e_{k+1} >= 0` | m |
//!
//! `p` is the position relative to now and `c_k` the position that would give exactly the desired
//! gap to the predicted leader, so the gap is `d_des - z` and the objective carries no large
//! linear terms (a centred problem converges in fewer interior-point iterations). Engine drag and
//! brakes are one variable because, for fuel, both just dissipate kinetic energy.
//!
//! Units are kN, t, m, s, so the cost is in kJ and the matrix entries stay within a few decades.
//!
//! Dynamics (equalities), linearised around a nominal speed profile `vbar` (the previous plan,
//! shifted) with the road angle taken as the mean grade between the nominal positions:
//!
//! `m (v_{k+1} - v_k) = h_k (Fp_k - B_k - k_a (2 vbar_m v_m - vbar_m^2) - k_r cos a_k - k_g sin a_k)`
//! with `v_m = (v_k + v_{k+1}) / 2` (trapezoidal drag), and `p_{k+1} = p_k + h_k v_m`.
//!
//! Inequalities: force limits at the nominal speeds (`max_traction_force`; engine drag in the
//! gear the shift strategy would pick plus `max_brake_force`), `0 <= v <= v_max`, and the soft
//! minimum gap `leader_safe_k - s0 - p_k >= d_min - e_k`.
//!
//! Cost (every running term weighted by its step length, so a coarse grid approximates the same
//! integral):
//! - fuel: traction work `w_fuel h Fp vbar` (linear in `Fp`; the fuel map is close to
//!   proportional to work at the operating points a truck cruises at);
//! - braking: `w_brake h B vbar` (dissipated work) plus a small quadratic term;
//! - gap: `w_gap h trust(tau) (gap - d_des)^2 = w_gap h trust z^2`, with the trust in the leader
//!   prediction `1 / (1 + tau / gap_trust_s)` fading over the horizon;
//! - smoothness of the net force `u = Fp - B`: `w_smooth (u_k - u_{k-1})^2 / h`, the first
//!   term against the force applied last;
//! - slack: `w_slack_lin h e + w_slack_quad h e^2`;
//! - terminal: `w_terminal_speed (v_N - v_leader,N)^2 + w_terminal_gap (gap_N - d_des)^2`.
//!
//! Fast problem first, full problem when needed: the QP above (the full problem) is only solved
//! when the optimum of a smaller one is not also its optimum. The fast problem has a hard minimum
//! gap and no slack variables, and drops `B <= B_max` and `v >= 0` (in closed loop on a hilly
//! road they bound practically no instance; `v <= v_max` and `Fp <= Fp_max` do bind and stay).
//! Its optimum solves the full problem when it keeps the dropped bounds and no minimum-gap
//! multiplier exceeds `w_slack_lin h` (then `e = 0`, with the difference as the multiplier of
//! `e >= 0`, satisfies the full problem's optimality conditions); otherwise, or when the fast
//! problem is infeasible or fails, the full problem is solved. Per interval the fast problem has
//! 4 variables, 2 equalities and 5 inequalities against 5, 2 and 8: at N = 64 a KKT dimension of
//! 704 instead of 960, and about three interior-point iterations fewer.
//!
//! Forces below `FORCE_RESOLUTION_KN` (1 N) are reported as zero. When the plan coasts
//! (`Fp = B = 0`, about a third of the steps on a hilly road) the interior-point optimum leaves
//! both forces a residual of about 1e-7 kN, so the net force is about `+-1e-4 N` with a sign
//! that depends on the last digits of the iteration. The truck's fuel map jumps at zero torque
//! (cut-off at or below it, the zero-torque fuel just above), so without the threshold that sign
//! decided whether a coasting step burnt fuel, and any change of the formulation (this one, or
//! another tolerance) moved the closed-loop fuel by tenths of a percent on the same trajectory.
//!
//! The sparsity patterns of `P` and `A` are built once per problem; later instances only
//! overwrite numbers (`update_A`, `update_q`, `update_b`; `P` is constant), so clarabel keeps its
//! equilibration, its KKT structure and the symbolic (AMD) factorisation. Clarabel 0.10 is an
//! interior-point solver without a warm start from a previous primal-dual point, so there is none.
//!
//! Where a solve spends its time (timers around one step at N = 64 on recorded instances):
//! assembly about 3 %, clarabel's interior-point loop the rest, about 13 iterations of the fast
//! problem, each a numeric LDL refactorisation of the KKT matrix and two solves with it. With
//! clarabel's default iterative refinement the solves cost more than the factorisation, so the
//! fast configuration switches refinement off ([`QpSettings::refine_kkt`]), halving the step.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus, SupportedConeT, ZeroConeT,
};
use serde::{Deserialize, Serialize};

use crate::road::Road;
use crate::vehicle::TruckParams;

const FP: usize = 0;
const BR: usize = 1;
const V: usize = 2;
const Z: usize = 3;
/// Slack slot (full problem only).
const E: usize = 4;
/// Forces below this are zero [kN] (see the module docs): far above the residual an
/// interior-point optimum leaves a force at its bound 0 (about 1e-7 kN), far below any force
/// that matters for driving (1 N is 2.5e-5 m/s^2 on 40 t).
const FORCE_RESOLUTION_KN: f64 = 1e-3;
/// A bound dropped from the fast problem counts as broken beyond this [kN, m/s].
const DROPPED_BOUND_TOL: f64 = 1e-4;

/// Which of the two problems a solver holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    /// The full problem: soft minimum gap with its slack variable, all bounds. Otherwise the
    /// fast one: hard minimum gap, no slack, no `B <= B_max`, no `v >= 0`.
    full: bool,
}

impl Layout {
    const FAST: Layout = Layout { full: false };
    const FULL: Layout = Layout { full: true };

    /// Decision variables per interval.
    fn nv(self) -> usize {
        if self.full {
            5
        } else {
            4
        }
    }

    /// Inequality rows per interval.
    fn ni(self) -> usize {
        if self.full {
            8
        } else {
            5
        }
    }

    /// The minimum-gap row among an interval's inequality rows.
    fn gap_row(self) -> usize {
        if self.full {
            5
        } else {
            3
        }
    }
}

/// Weights of the cost (units: kJ per unit of the penalised quantity, see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcWeights {
    /// Per kJ of traction work (the fuel proxy). 1 by definition: the other weights are relative.
    pub fuel: f64,
    /// Per kJ of brake work: braking throws away energy bought with fuel earlier.
    pub brake: f64,
    /// Quadratic brake force term [kJ / (kN^2 s)], keeps braking spread rather than peaky.
    pub brake_quad: f64,
    /// Gap deviation from the desired gap [kJ / (m^2 s)]: a 10 m error held for a minute costs
    /// about a third of the fuel of that minute at cruise.
    pub gap: f64,
    /// Net force rate [kJ s / kN^2].
    pub smooth: f64,
    /// Tiny quadratic on traction [kJ / (kN^2 s)] for a unique optimum.
    pub regularisation: f64,
    /// Minimum-gap slack, linear [kJ / (m s)] and quadratic [kJ / (m^2 s)]: far above any fuel
    /// gain and above the gap cost of falling far behind a leader the prediction has climbing
    /// faster than a truck can (at 1e3 the QP planned through the safe gap to stay close to such
    /// a leader later; at 1e5 a metre of slack costs more than braking from 80 to 60 km/h).
    pub slack_lin: f64,
    pub slack_quad: f64,
    /// End of the horizon: speed error to the predicted leader [kJ / (m/s)^2] and gap error [kJ / m^2].
    pub terminal_speed: f64,
    pub terminal_gap: f64,
    /// Trust in the leader prediction fades over the horizon: the gap weight at time `tau` is
    /// `gap / (1 + tau / gap_trust_s)` (the terminal gap weight likewise at the horizon end).
    /// A predicted position far ahead is uncertain and will be re-planned anyway. 0: no fading.
    pub gap_trust_s: f64,
}

impl Default for MpcWeights {
    fn default() -> Self {
        MpcWeights {
            fuel: 1.0,
            brake: 0.3,
            brake_quad: 0.05,
            gap: 0.5,
            smooth: 0.5,
            regularisation: 1e-3,
            slack_lin: 1e5,
            slack_quad: 1e2,
            terminal_speed: 50.0,
            terminal_gap: 5.0,
            gap_trust_s: 10.0,
        }
    }
}

/// The horizon's time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Step lengths h_k [s], k = 0..N-1.
    pub h: Vec<f64>,
    /// Node times tau_k [s], k = 0..N (tau_0 = 0).
    pub tau: Vec<f64>,
}

impl Grid {
    /// Steps of `dt` up to `fine_s`, then steps of `coarse_dt` up to `horizon_s` (the last step
    /// is shortened to end exactly at the horizon). `coarse_dt == dt` gives a uniform grid.
    pub fn new(horizon_s: f64, dt: f64, fine_s: f64, coarse_dt: f64) -> Grid {
        let mut h = Vec::new();
        let mut t = 0.0;
        while t < horizon_s - 1e-9 {
            let step = if t < fine_s - 1e-9 { dt } else { coarse_dt };
            let step = step.min(horizon_s - t);
            h.push(step);
            t += step;
        }
        let mut tau = Vec::with_capacity(h.len() + 1);
        tau.push(0.0);
        let mut acc = 0.0;
        for &x in &h {
            acc += x;
            tau.push(acc);
        }
        Grid { h, tau }
    }

    /// Number of intervals N.
    pub fn steps(&self) -> usize {
        self.h.len()
    }
}

/// One QP instance in SI units: the state now, the leader over the horizon, the nominal profile.
/// Profiles are sampled every `sample_dt_s` from now (element 0 is now), independently of the
/// QP's grid, so the same recorded instance can be solved on any grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpInstance {
    /// Follower speed [m/s] and position [m] now.
    pub v0: f64,
    pub s0: f64,
    /// Follower's current gear.
    pub gear: usize,
    /// Net longitudinal force applied over the last step [N] (for the smoothness term).
    pub u_prev_n: f64,
    /// Sample step of the profiles below [s].
    pub sample_dt_s: f64,
    /// Leader rear position (front position minus its length) [m].
    pub leader_rear_s: Vec<f64>,
    /// Leader speed [m/s].
    pub leader_v: Vec<f64>,
    /// Bound used by the minimum-gap constraint (the leader rear, or a worst case below it while
    /// the radar is blind) [m].
    pub leader_safe_s: Vec<f64>,
    /// Nominal follower speed (linearisation point) [m/s].
    pub nominal_v: Vec<f64>,
}

impl QpInstance {
    /// Linear interpolation of a profile at time `tau` from now (held past the end).
    fn at(&self, profile: &[f64], tau: f64) -> f64 {
        let x = (tau / self.sample_dt_s).max(0.0);
        let i = x.floor() as usize;
        match (profile.get(i), profile.get(i + 1)) {
            (Some(&a), Some(&b)) => a + (x - i as f64) * (b - a),
            (Some(&a), None) => a,
            _ => profile.last().copied().unwrap_or(f64::NAN),
        }
    }

    /// Leader rear positions past the end of the profile continue at the last speed.
    fn leader_at(&self, profile: &[f64], tau: f64) -> f64 {
        let end = (profile.len().saturating_sub(1)) as f64 * self.sample_dt_s;
        let v_end = self.leader_v.last().copied().unwrap_or(0.0).max(0.0);
        self.at(profile, tau) + v_end * (tau - end).max(0.0)
    }
}

/// An instance sampled on the QP's grid nodes.
struct OnGrid {
    leader_rear_s: Vec<f64>,
    leader_v: Vec<f64>,
    leader_safe_s: Vec<f64>,
    nominal_v: Vec<f64>,
}

/// The problem's fixed parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSettings {
    pub desired_gap_m: f64,
    pub min_gap_m: f64,
    pub v_max_mps: f64,
    pub weights: MpcWeights,
    pub max_iter: u32,
    /// Relative and absolute duality-gap and feasibility tolerance of clarabel.
    pub tolerance: f64,
    /// Iterative refinement of every KKT solve (clarabel's default). It costs about half the
    /// solve time here; without it the interior-point iteration converges in the same number of
    /// steps at a 1e-6 tolerance, because the static regularisation (1e-8) it corrects for is
    /// far below that tolerance.
    pub refine_kkt: bool,
}

/// How a QP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QpStatus {
    Solved,
    /// Solved to clarabel's reduced accuracy; the plan is used.
    AlmostSolved,
    Infeasible,
    MaxIterations,
    NumericalError,
    /// The instance had non-finite or mis-sized data; the solver was not called.
    BadInput,
    /// The solver panicked; it is rebuilt on the next call.
    SolverPanic,
}

impl QpStatus {
    pub fn usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }

    fn from_clarabel(s: SolverStatus) -> QpStatus {
        match s {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => QpStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            _ => QpStatus::NumericalError,
        }
    }
}

/// The optimal plan in SI units on the grid (nodes 0..=N for states, intervals 0..N for forces).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct QpPlan {
    pub tau: Vec<f64>,
    pub v: Vec<f64>,
    /// Follower position relative to the start [m].
    pub p: Vec<f64>,
    /// Gap to the predicted leader [m].
    pub gap: Vec<f64>,
    pub traction_n: Vec<f64>,
    /// Retarding force: engine drag first, then retarder and service brake [N].
    pub brake_n: Vec<f64>,
    /// Largest minimum-gap slack used [m].
    pub max_slack_m: f64,
}

#[derive(Debug, Clone)]
pub struct QpResult {
    pub status: QpStatus,
    /// Wall time of data update + solve [ms].
    pub solve_ms: f64,
    pub iterations: u32,
    /// Present when `status.usable()`.
    pub plan: Option<QpPlan>,
}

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

/// Triplet collector; the order of pushes must not depend on the data.
#[derive(Default)]
struct Triplets {
    ij: Vec<(usize, usize)>,
    v: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, i: usize, j: usize, v: f64) {
        self.ij.push((i, j));
        self.v.push(v);
    }

    /// Upper-triangular entry of a symmetric matrix.
    fn push_sym(&mut self, i: usize, j: usize, v: f64) {
        self.push(i.min(j), i.max(j), v);
    }
}

struct Assembled {
    p: Triplets,
    a: Triplets,
    q: Vec<f64>,
    b: Vec<f64>,
}

/// Linearisation data per interval, derived from the nominal profile.
struct Stage {
    m: f64,
    ka_vbar: f64,
    const_force: f64,
    vbar: f64,
    f_max: f64,
    /// Engine drag plus brakes [kN].
    b_max: f64,
}

/// Primal solution and the multipliers of the rows (clarabel's `z`, unscaled).
#[derive(Default)]
struct Solution {
    x: Vec<f64>,
    z: Vec<f64>,
}

/// A persistent clarabel solver for one layout, with the sparsity patterns it was built on.
struct Persistent {
    p_pattern: Option<Pattern>,
    a_pattern: Option<Pattern>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
}

impl Persistent {
    fn new(n: usize, layout: Layout) -> Persistent {
        Persistent {
            p_pattern: None,
            a_pattern: None,
            cones: vec![ZeroConeT(2 * n), NonnegativeConeT(layout.ni() * n)],
            solver: None,
        }
    }
}

/// The follower QP with its persistent solvers: the fast problem, and the full one for the
/// instances whose fast optimum is not the full one.
pub struct MpcQp {
    grid: Grid,
    settings: QpSettings,
    params: TruckParams,
    fast_first: bool,
    fast: Persistent,
    full: Persistent,
}

impl MpcQp {
    pub fn new(grid: Grid, settings: QpSettings, params: TruckParams) -> MpcQp {
        let n = grid.steps();
        MpcQp {
            grid,
            settings,
            params,
            fast_first: true,
            fast: Persistent::new(n, Layout::FAST),
            full: Persistent::new(n, Layout::FULL),
        }
    }

    /// Whether the fast problem is tried first (the default). Off, every instance is solved as
    /// the full problem: the same optimum (see the module docs), slower; for measurements.
    pub fn set_fast_first(&mut self, on: bool) {
        self.fast_first = on;
    }

    fn first_layout(&self) -> Layout {
        if self.fast_first {
            Layout::FAST
        } else {
            Layout::FULL
        }
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Variables of the problem solved first (the fast one unless switched off).
    pub fn n_variables(&self) -> usize {
        self.first_layout().nv() * self.grid.steps()
    }

    /// Rows of the problem solved first (the fast one unless switched off).
    pub fn n_constraints(&self) -> usize {
        (2 + self.first_layout().ni()) * self.grid.steps()
    }

    fn check(&self, inst: &QpInstance) -> bool {
        let vecs = [
            &inst.leader_rear_s,
            &inst.leader_v,
            &inst.leader_safe_s,
            &inst.nominal_v,
        ];
        vecs.iter()
            .all(|v| !v.is_empty() && v.iter().all(|x| x.is_finite()))
            && [inst.v0, inst.s0, inst.u_prev_n]
                .iter()
                .all(|x| x.is_finite())
            && inst.sample_dt_s.is_finite()
            && inst.sample_dt_s > 0.0
            && inst.gear < self.params.n_gears()
    }

    fn on_grid(&self, inst: &QpInstance) -> OnGrid {
        let tau = &self.grid.tau;
        OnGrid {
            leader_rear_s: tau
                .iter()
                .map(|&t| inst.leader_at(&inst.leader_rear_s, t))
                .collect(),
            leader_v: tau.iter().map(|&t| inst.at(&inst.leader_v, t)).collect(),
            leader_safe_s: tau
                .iter()
                .map(|&t| inst.leader_at(&inst.leader_safe_s, t))
                .collect(),
            nominal_v: tau.iter().map(|&t| inst.at(&inst.nominal_v, t)).collect(),
        }
    }

    fn stages(&self, inst: &QpInstance, og: &OnGrid, road: &Road) -> Vec<Stage> {
        let p = &self.params;
        let g = &self.grid;
        let mut s = inst.s0;
        let mut out = Vec::with_capacity(g.steps());
        for k in 0..g.steps() {
            let (v_a, v_b) = (og.nominal_v[k].max(0.0), og.nominal_v[k + 1].max(0.0));
            let vbar = 0.5 * (v_a + v_b);
            let s_next = s + g.h[k] * vbar;
            let grade = road.mean_grade(s, s_next);
            let norm = (1.0 + grade * grade).sqrt();
            let (sin_a, cos_a) = (grade / norm, 1.0 / norm);
            let gear = if k == 0 {
                inst.gear
            } else {
                p.shift.initial_gear(p, vbar)
            };
            // A standing truck does not roll back (parking brake), so the static resistance
            // fades in over the first half metre per second.
            let static_scale = (vbar / 0.5).clamp(0.0, 1.0);
            let ka = p.k_a() / 1000.0;
            out.push(Stage {
                m: p.m_tot(gear) / 1000.0,
                ka_vbar: ka * vbar,
                const_force: ka * vbar * vbar
                    - static_scale * (p.k_r() * cos_a + p.k_g() * sin_a) / 1000.0,
                vbar,
                f_max: p.max_traction_force(vbar) / 1000.0,
                b_max: ((-p.k_e(gear) * p.coast_torque(vbar, gear)).max(0.0)
                    + p.max_brake_force(vbar))
                    / 1000.0,
            });
            s = s_next;
        }
        out
    }

    /// The problem data of one layout.
    fn assemble(&self, inst: &QpInstance, og: &OnGrid, st: &[Stage], lay: Layout) -> Assembled {
        let g = &self.grid;
        let n = g.steps();
        let w = &self.settings.weights;
        let (nv, ni) = (lay.nv(), lay.ni());
        let nx = nv * n;
        let mut p = Triplets::default();
        let mut a = Triplets::default();
        let mut q = vec![0.0; nx];
        let mut b = vec![0.0; (2 + ni) * n];
        let x = |k: usize, slot: usize| nv * k + slot;
        let d_des = self.settings.desired_gap_m;
        let d_min = self.settings.min_gap_m;
        let v0 = inst.v0.max(0.0);
        // Target positions c_k (relative to now) for the desired gap.
        let c: Vec<f64> = og
            .leader_rear_s
            .iter()
            .map(|&rear| rear - inst.s0 - d_des)
            .collect();
        for k in 0..n {
            let h = g.h[k];
            let sg = &st[k];
            // --- Equalities.
            let (r_v, r_p) = (2 * k, 2 * k + 1);
            let c_next = sg.m + h * sg.ka_vbar;
            let c_cur = -sg.m + h * sg.ka_vbar;
            a.push(r_v, x(k, V), c_next);
            a.push(r_v, x(k, FP), -h);
            a.push(r_v, x(k, BR), h);
            b[r_v] = h * sg.const_force;
            // z_{k+1} - z_k - h/2 (v_k + v_{k+1}) = -(c_{k+1} - c_k), with z_0 = -c_0.
            a.push(r_p, x(k, Z), 1.0);
            a.push(r_p, x(k, V), -0.5 * h);
            b[r_p] = -(c[k + 1] - c[k]);
            if k == 0 {
                b[r_v] -= c_cur * v0;
                b[r_p] += 0.5 * h * v0 - c[0];
            } else {
                a.push(r_v, x(k - 1, V), c_cur);
                a.push(r_p, x(k - 1, Z), -1.0);
                a.push(r_p, x(k - 1, V), -0.5 * h);
            }
            // --- Inequalities (A x <= b).
            let r = 2 * n + ni * k;
            let tau = g.tau[k + 1];
            let v_cap = self.settings.v_max_mps.max(inst.v0 - 2.0 * tau);
            // Rows `A x <= b` as (slot, coefficient) terms and bound; the full problem's in the
            // order they had before the fast problem existed, so that it is the same problem.
            let gap_row = (
                if lay.full {
                    &[(Z, 1.0), (E, -1.0)][..]
                } else {
                    &[(Z, 1.0)][..]
                },
                og.leader_safe_s[k + 1] - inst.s0 - d_min - c[k + 1],
            );
            let rows: Vec<(&[(usize, f64)], f64)> = if lay.full {
                vec![
                    (&[(FP, 1.0)], sg.f_max),
                    (&[(FP, -1.0)], 0.0),
                    (&[(BR, 1.0)], sg.b_max),
                    (&[(BR, -1.0)], 0.0),
                    (&[(E, -1.0)], 0.0),
                    gap_row,
                    (&[(V, -1.0)], 0.0),
                    (&[(V, 1.0)], v_cap),
                ]
            } else {
                vec![
                    (&[(FP, 1.0)], sg.f_max),
                    (&[(FP, -1.0)], 0.0),
                    (&[(BR, -1.0)], 0.0),
                    gap_row,
                    (&[(V, 1.0)], v_cap),
                ]
            };
            debug_assert_eq!(rows.len(), ni);
            debug_assert_eq!(rows[lay.gap_row()].1, gap_row.1);
            for (i, &(terms, bound)) in rows.iter().enumerate() {
                for &(slot, coef) in terms {
                    a.push(r + i, x(k, slot), coef);
                }
                b[r + i] = bound;
            }

            // --- Cost.
            q[x(k, FP)] += w.fuel * h * sg.vbar;
            q[x(k, BR)] += w.brake * h * sg.vbar;
            p.push_sym(x(k, FP), x(k, FP), 2.0 * w.regularisation * h);
            p.push_sym(x(k, BR), x(k, BR), 2.0 * w.brake_quad * h);
            let trust = if w.gap_trust_s > 0.0 {
                1.0 / (1.0 + (g.tau[k] + 0.5 * h) / w.gap_trust_s)
            } else {
                1.0
            };
            let mut wg = w.gap * h * trust;
            let mut wv = 0.0;
            if k + 1 == n {
                wg += w.terminal_gap * trust;
                wv = w.terminal_speed;
            }
            p.push_sym(x(k, Z), x(k, Z), 2.0 * wg);
            p.push_sym(x(k, V), x(k, V), 2.0 * wv);
            q[x(k, V)] += -2.0 * wv * og.leader_v[k + 1];
            if lay.full {
                q[x(k, E)] += w.slack_lin * h;
                p.push_sym(x(k, E), x(k, E), 2.0 * w.slack_quad * h);
            }
            // Smoothness of the net force u = Fp - B.
            let net = [(FP, 1.0), (BR, -1.0)];
            if k == 0 {
                let ws = w.smooth / h;
                let u_prev = inst.u_prev_n / 1000.0;
                for (i, &(si, ci)) in net.iter().enumerate() {
                    for &(sj, cj) in &net[i..] {
                        p.push_sym(x(0, si), x(0, sj), 2.0 * ws * ci * cj);
                    }
                    q[x(0, si)] += -2.0 * ws * ci * u_prev;
                }
            } else {
                let ws = w.smooth / (0.5 * (g.h[k - 1] + h));
                let terms = [
                    (x(k - 1, FP), -1.0),
                    (x(k - 1, BR), 1.0),
                    (x(k, FP), 1.0),
                    (x(k, BR), -1.0),
                ];
                for (i, &(vi, ci)) in terms.iter().enumerate() {
                    for &(vj, cj) in &terms[i..] {
                        p.push_sym(vi, vj, 2.0 * ws * ci * cj);
                    }
                }
            }
        }
        Assembled { p, a, q, b }
    }

    /// Solves one instance. Never panics: every failure is a [`QpStatus`].
    pub fn solve(&mut self, inst: &QpInstance, road: &Road) -> QpResult {
        let start = Instant::now();
        let fail = |status, iterations, start: Instant| QpResult {
            status,
            solve_ms: start.elapsed().as_secs_f64() * 1e3,
            iterations,
            plan: None,
        };
        if !self.check(inst) {
            return fail(QpStatus::BadInput, 0, start);
        }
        let og = self.on_grid(inst);
        let st = self.stages(inst, &og, road);
        let layouts: &[Layout] = if self.fast_first {
            &[Layout::FAST, Layout::FULL]
        } else {
            &[Layout::FULL]
        };
        let mut iterations = 0;
        let mut solution = None;
        for &lay in layouts {
            let asm = self.assemble(inst, &og, &st, lay);
            if !(asm.q.iter().chain(&asm.b).all(|x| x.is_finite())
                && asm.a.v.iter().chain(&asm.p.v).all(|x| x.is_finite()))
            {
                return fail(QpStatus::BadInput, iterations, start);
            }
            let persistent = if lay.full {
                &mut self.full
            } else {
                &mut self.fast
            };
            let settings = &self.settings;
            let nx = lay.nv() * self.grid.steps();
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                solve_assembled(persistent, settings, nx, &asm)
            }));
            let (status, its, sol) = match outcome {
                Ok(r) => r,
                Err(_) => {
                    persistent.solver = None;
                    return fail(QpStatus::SolverPanic, iterations, start);
                }
            };
            iterations += its;
            let done = lay.full || (status.usable() && self.fast_is_full(&st, &sol));
            solution = Some((status, lay, sol.x));
            if done {
                break;
            }
        }
        let (status, lay, x) =
            solution.unwrap_or((QpStatus::NumericalError, Layout::FULL, Vec::new()));
        let solve_ms = start.elapsed().as_secs_f64() * 1e3;
        let plan = status.usable().then(|| self.plan(inst, &og, lay, &x));
        QpResult {
            status,
            solve_ms,
            iterations,
            plan,
        }
    }

    /// Whether the fast optimum is the full problem's: it keeps the bounds the fast problem
    /// drops, and no minimum-gap multiplier exceeds the slack's linear weight (then the slack
    /// stays 0 in the full problem: its bound `e >= 0` takes the difference as multiplier).
    fn fast_is_full(&self, st: &[Stage], sol: &Solution) -> bool {
        let lay = Layout::FAST;
        let (nv, ni, n) = (lay.nv(), lay.ni(), st.len());
        let w_slack = self.settings.weights.slack_lin;
        st.iter()
            .zip(&self.grid.h)
            .enumerate()
            .all(|(k, (sg, &h))| {
                let at = |slot: usize| sol.x.get(nv * k + slot).copied().unwrap_or(0.0);
                let gap_multiplier = sol
                    .z
                    .get(2 * n + ni * k + lay.gap_row())
                    .copied()
                    .unwrap_or(f64::INFINITY);
                at(BR) <= sg.b_max + DROPPED_BOUND_TOL
                    && at(V) >= -DROPPED_BOUND_TOL
                    && gap_multiplier <= w_slack * h
            })
    }

    fn plan(&self, inst: &QpInstance, og: &OnGrid, lay: Layout, x: &[f64]) -> QpPlan {
        let n = self.grid.steps();
        let nv = lay.nv();
        let mut plan = QpPlan {
            tau: self.grid.tau.clone(),
            v: Vec::with_capacity(n + 1),
            p: Vec::with_capacity(n + 1),
            gap: Vec::with_capacity(n + 1),
            traction_n: Vec::with_capacity(n),
            brake_n: Vec::with_capacity(n),
            max_slack_m: 0.0,
        };
        plan.v.push(inst.v0);
        plan.p.push(0.0);
        plan.gap.push(og.leader_rear_s[0] - inst.s0);
        for k in 0..n {
            let at = |slot: usize| x.get(nv * k + slot).copied().unwrap_or(0.0);
            plan.traction_n.push(resolved(at(FP)) * 1000.0);
            plan.brake_n.push(resolved(at(BR)) * 1000.0);
            plan.v.push(at(V));
            let pos = at(Z) + og.leader_rear_s[k + 1] - inst.s0 - self.settings.desired_gap_m;
            plan.p.push(pos);
            plan.gap.push(self.settings.desired_gap_m - at(Z));
            if lay.full {
                plan.max_slack_m = plan.max_slack_m.max(at(E));
            }
        }
        plan
    }
}

/// A force variable of the solution [kN], zero below the solver's resolution.
fn resolved(f: f64) -> f64 {
    if f < FORCE_RESOLUTION_KN {
        0.0
    } else {
        f
    }
}

/// Updates the persistent solver with new data (or builds it on the first call, or when the
/// pattern does not match) and solves. `P` is the same for every instance of a layout.
fn solve_assembled(
    ps: &mut Persistent,
    settings: &QpSettings,
    nx: usize,
    asm: &Assembled,
) -> (QpStatus, u32, Solution) {
    let updated = match (&mut ps.solver, &ps.a_pattern, &ps.p_pattern) {
        (Some(solver), Some(ap), Some(_)) if ap.slot.len() == asm.a.v.len() => {
            let a_nz = ap.values(&asm.a.v);
            solver.update_A(&a_nz).is_ok()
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
