//! The follower's quadratic program, solved by a stage-wise interior point ([`riccati`], the
//! problem in its stage form in [`stage_form`]) with clarabel as the reference and fallback.
//!
//! Time grid `tau_0 = 0 < tau_1 < ... < tau_N` with steps `h_k` (uniform, or fine steps first and
//! coarse steps later, see [`Grid`]). Per interval `k` the decision variables are, in this order,
//!
//! | slot | variable | unit |
//! |---|---|---|
//! | 0 | engine force `Fp_k >= -D_k` (traction; down to the engine drag `D_k` at the motoring torque, fuel cut-off), costs fuel linearly from `-D_k` | kN |
//! | 1 | brake force `B_k >= 0`: retarder and service brake (no fuel) | kN |
//! | 2 | speed at the end of the interval `v_{k+1}` | m/s |
//! | 3 | position error at the end of the interval `z_{k+1} = p_{k+1} - c_{k+1}` | m |
//! | 4 | slack of the minimum gap at `tau_{k+1}`, `e_{k+1} >= 0` | m |
//!
//! `p` is the position relative to now and `c_k` the position that would give exactly the desired
//! gap to the predicted leader, so the gap is `d_des - z` and the objective carries no large
//! linear terms (a centred problem converges in fewer interior-point iterations). Engine drag is
//! part of `Fp`, not of `B`, because a dragged engine between its motoring torque and zero is
//! partly fuelled (`vehicle::fuel_map`): the fuel falls on about the same line as above zero
//! torque, down to 0 at the drag, so zero torque is not free and only full drag is.
//!
//! Units are kN, t, m, s, so the cost is in kJ and the matrix entries stay within a few decades.
//!
//! The equalities, inequalities and cost are in [`problem`]; a smaller problem is solved first
//! and checked to have the same optimum ([`fast`]); [`solver`] holds the clarabel glue. By
//! default the stage form is solved first and clarabel only when that fails or its optimum needs
//! the minimum-gap slack ([`QpResult::fallback`]).
//!
//! Forces below `FORCE_RESOLUTION_KN` (1 N) are reported as zero: an interior-point optimum
//! leaves a force at its bound a residual of about 1e-7 kN whose sign depends on the last
//! digits of the iteration. (The fuel map no longer jumps at zero torque, so the residual no
//! longer decides whether a step burns fuel; the threshold only keeps the plan's forces clean.)
//!
//! Where a solve spends its time (timers around one step at N = 64 on recorded instances):
//! assembly about 3 %, clarabel's interior-point loop the rest, about 13 iterations of the fast
//! problem, each a numeric LDL refactorisation of the KKT matrix and two solves with it. With
//! clarabel's default iterative refinement the solves cost more than the factorisation, so the
//! fast configuration switches refinement off ([`QpSettings::refine_kkt`]), halving the step.

mod fast;
mod fuel_price;
mod grid;
mod problem;
mod riccati;
mod solver;
mod stage_form;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use clarabel::solver::SolverStatus;
use serde::Serialize;

use crate::road::Road;
use crate::vehicle::TruckParams;

pub use fuel_price::FuelPrice;
use fuel_price::FuelPricer;
use grid::OnGrid;
pub use grid::{Grid, QpInstance};
pub use problem::MpcWeights;
use problem::{Layout, BR, E, FP, V, Z};
use solver::{solve_assembled, Persistent};
pub use stage_form::CrossCheck;
use stage_form::{new_ipm, FollowerIpm};

/// Forces below this are zero [kN] (see the module docs): far above the residual an
/// interior-point optimum leaves a force at its bound 0 (about 1e-7 kN), far below any force
/// that matters for driving (1 N is 2.5e-5 m/s^2 on 40 t).
const FORCE_RESOLUTION_KN: f64 = 1e-3;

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
    /// Try the stage-wise interior point ([`riccati`]) first; clarabel solves the instances it
    /// does not (see [`QpResult::fallback`]). False: clarabel only.
    pub stagewise: bool,
    /// Gap-dependent drag of the follower (see `problem.rs`); None: constant drag.
    pub drafting: Option<crate::vehicle::Drafting>,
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
    /// The stage-wise solver was tried and clarabel solved the instance instead (it did not
    /// converge, or its optimum needed the minimum-gap slack).
    pub fallback: bool,
}

/// The follower QP with its solvers: the stage-wise interior point first, then clarabel's
/// fast problem, and clarabel's full one for the instances whose optimum needs the slack.
pub struct MpcQp {
    grid: Grid,
    settings: QpSettings,
    params: TruckParams,
    pricer: FuelPricer,
    stagewise_first: bool,
    fast_first: bool,
    stagewise: FollowerIpm,
    fast: Persistent,
    full: Persistent,
}

impl MpcQp {
    pub fn new(grid: Grid, settings: QpSettings, params: TruckParams) -> MpcQp {
        let n = grid.steps();
        let stagewise = new_ipm(settings.max_iter);
        let stagewise_first = settings.stagewise;
        let pricer = FuelPricer::new(settings.weights.fuel_price, &params);
        MpcQp {
            grid,
            settings,
            stagewise_first,
            stagewise,
            pricer,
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

    /// Whether the stage-wise interior point ([`riccati`]) is tried first (the default). Off,
    /// clarabel solves every instance (the reference path).
    pub fn set_stagewise_first(&mut self, on: bool) {
        self.stagewise_first = on;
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

    /// Solves one instance. Never panics: every failure is a [`QpStatus`].
    pub fn solve(&mut self, inst: &QpInstance, road: &Road) -> QpResult {
        let start = Instant::now();
        let mut fallback = false;
        let fail = |status, iterations, start: Instant, fallback| QpResult {
            status,
            solve_ms: start.elapsed().as_secs_f64() * 1e3,
            iterations,
            plan: None,
            fallback,
        };
        if !self.check(inst) {
            return fail(QpStatus::BadInput, 0, start, false);
        }
        let og = self.on_grid(inst);
        let st = self.stages(inst, &og, road);
        let mut iterations = 0;
        if self.stagewise_first {
            let outcome = catch_unwind(AssertUnwindSafe(|| self.solve_stagewise(inst, &og, &st)));
            if let Ok(out) = outcome {
                if let Some(x) = out.x_full {
                    return QpResult {
                        status: QpStatus::Solved,
                        solve_ms: start.elapsed().as_secs_f64() * 1e3,
                        iterations: out.iterations,
                        plan: Some(self.plan(inst, &og, Layout::FULL, &x)),
                        fallback: false,
                    };
                }
                iterations = out.iterations;
            }
            fallback = true;
        }
        let layouts: &[Layout] = if self.fast_first {
            &[Layout::FAST, Layout::FULL]
        } else {
            &[Layout::FULL]
        };
        let mut solution = None;
        for &lay in layouts {
            let asm = self.assemble(inst, &og, &st, lay);
            if !(asm.q.iter().chain(&asm.b).all(|x| x.is_finite())
                && asm.a.v.iter().chain(&asm.p.v).all(|x| x.is_finite()))
            {
                return fail(QpStatus::BadInput, iterations, start, fallback);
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
                    return fail(QpStatus::SolverPanic, iterations, start, fallback);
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
            fallback,
        }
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
            // The plan's retarding force is engine drag (the negative part of Fp) plus brakes.
            let (fp, br) = (at(FP), at(BR));
            plan.traction_n.push(resolved(fp.max(0.0)) * 1000.0);
            plan.brake_n.push(resolved((-fp).max(0.0) + br) * 1000.0);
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

#[cfg(test)]
mod tests {
    //! Hand-derivable optima and input checks, in the style of clarabel's tests/basic_qp.rs.

    use super::*;
    use crate::road::RoadBuilder;
    use crate::vehicle::presets;

    const V: f64 = 22.0;
    const D_DES: f64 = 24.0;

    /// Three 1 s steps, solved to 1e-8 (the full resolution's tolerance).
    fn tiny_qp(weights: MpcWeights) -> MpcQp {
        let settings = QpSettings {
            desired_gap_m: D_DES,
            min_gap_m: 12.0,
            v_max_mps: 25.0,
            weights,
            max_iter: 100,
            tolerance: 1e-8,
            refine_kkt: true,
            stagewise: true,
            drafting: None,
        };
        MpcQp::new(Grid::new(3.0, 1.0, 3.0, 1.0), settings, presets::vecto40t())
    }

    /// Follower at `V` on a level road, the leader at `V` exactly the desired gap ahead, and the
    /// force applied last the resistance at `V`.
    fn steady_instance() -> QpInstance {
        let p = presets::vecto40t();
        let samples = 6;
        let s0 = 100.0;
        QpInstance {
            v0: V,
            s0,
            gear: p.shift.initial_gear(&p, V),
            u_prev_n: p.resistance(V, 0.0),
            sample_dt_s: 1.0,
            leader_rear_s: (0..samples).map(|k| s0 + D_DES + V * k as f64).collect(),
            leader_v: vec![V; samples],
            leader_safe_s: (0..samples).map(|k| s0 + D_DES + V * k as f64).collect(),
            nominal_v: vec![V; samples],
        }
    }

    fn flat() -> Road {
        RoadBuilder::new("flat", 10.0).flat(2000.0).build()
    }

    #[test]
    fn on_a_level_road_behind_a_steady_leader_the_plan_holds_speed_and_gap() {
        // With no price on traction work (fuel 0) and a negligible regularisation, holding the
        // speed with the force equal to the resistance makes every remaining cost term zero:
        // gap error, force rate (the force applied last is that force), terminal speed and gap.
        // So that plan is the optimum.
        let weights = MpcWeights {
            fuel: 0.0,
            brake: 0.0,
            regularisation: 1e-9,
            ..MpcWeights::default()
        };
        let mut qp = tiny_qp(weights);
        let inst = steady_instance();
        let res = qp.solve(&inst, &flat());
        assert_eq!(res.status, QpStatus::Solved);
        let plan = res.plan.expect("a plan");
        let resistance = presets::vecto40t().resistance(V, 0.0);
        // The force-rate term has a curvature of at least 1 kJ/kN^2 (2 w_smooth / h), so a cost within
        // the 1e-8 tolerance puts the force within sqrt(1e-8) kN = 0.1 N of the optimum; the
        // regularisation moves it by 2e-9 * 5 kN / 1 kJ/kN^2, about 1e-5 N. Allow 1 N, the
        // force resolution of the plan.
        for (k, (&f, &b)) in plan.traction_n.iter().zip(&plan.brake_n).enumerate() {
            assert!(
                (f - b - resistance).abs() < 1.0,
                "step {k}: net force {} N vs resistance {resistance} N",
                f - b
            );
        }
        // 0.1 N over 1 s on 40 t moves the speed by 2.5e-6 m/s and the gap by less.
        for (k, (&v, &gap)) in plan.v.iter().zip(&plan.gap).enumerate() {
            assert!((v - V).abs() < 1e-4, "step {k}: v {v}");
            assert!((gap - D_DES).abs() < 1e-4, "step {k}: gap {gap}");
        }
        assert!(plan.max_slack_m < 1e-6);
    }

    #[test]
    fn with_the_fuel_priced_the_steady_plan_trades_some_gap_for_less_traction() {
        // The default weights price traction work linearly: at the point above every quadratic
        // term is stationary, so the optimum moves to less traction (the leader then draws
        // ahead a little). A sign check on the fuel term of the cost.
        let mut qp = tiny_qp(MpcWeights::default());
        let res = qp.solve(&steady_instance(), &flat());
        assert!(res.status.usable(), "{:?}", res.status);
        let plan = res.plan.expect("a plan");
        let resistance = presets::vecto40t().resistance(V, 0.0);
        assert!(
            plan.traction_n[0] < resistance - 1.0,
            "{:?}",
            plan.traction_n
        );
        assert!(plan.gap[3] > D_DES, "{:?}", plan.gap);
    }

    #[test]
    fn with_only_fuel_and_brakes_priced_the_plan_coasts_on_the_engine_drag() {
        // Nothing but fuel and braking cost: every force from zero torque down to the engine
        // drag burns fuel (less the further down, `vehicle::fuel_map`), braking beyond it
        // costs brake work. So the optimum is exactly the drag at the motoring torque: not
        // zero torque (which burns the zero-torque fuel), not the brakes.
        let weights = MpcWeights {
            gap: 0.0,
            smooth: 0.0,
            terminal_speed: 0.0,
            terminal_gap: 0.0,
            regularisation: 1e-9,
            ..MpcWeights::default()
        };
        let mut qp = tiny_qp(weights);
        let inst = steady_instance();
        let res = qp.solve(&inst, &flat());
        assert!(res.status.usable(), "{:?}", res.status);
        let plan = res.plan.expect("a plan");
        let p = presets::vecto40t();
        for (k, (&f, &b)) in plan.traction_n.iter().zip(&plan.brake_n).enumerate() {
            // The QP's drag is at the nominal speed (V) in the instance's gear at k = 0 and in
            // the shift strategy's gear after it, the same gear here.
            let gear = p.shift.initial_gear(&p, V);
            let drag = -p.k_e(gear) * p.coast_torque(V, gear);
            // The cost is linear in the forces, so at the 1e-8 tolerance the optimum sits on
            // its bound to well within the plan's 1 N force resolution.
            assert_eq!(f, 0.0, "step {k}: traction {f} N");
            assert!(
                (b - drag).abs() < 1.0,
                "step {k}: retarding {b} N vs drag {drag} N"
            );
        }
    }

    #[test]
    fn non_finite_or_mis_sized_input_is_bad_input_not_a_panic() {
        let road = flat();
        let mut qp = tiny_qp(MpcWeights::default());
        type Spoil = fn(&mut QpInstance);
        let cases: Vec<(&str, Spoil)> = vec![
            ("own speed NaN", |i| i.v0 = f64::NAN),
            ("own speed infinite", |i| i.v0 = f64::INFINITY),
            ("own position NaN", |i| i.s0 = f64::NAN),
            ("force applied last NaN", |i| i.u_prev_n = f64::NAN),
            ("leader position infinite", |i| {
                i.leader_rear_s[2] = f64::INFINITY
            }),
            ("leader speed NaN", |i| i.leader_v[1] = f64::NAN),
            ("safe gap bound NaN", |i| i.leader_safe_s[0] = f64::NAN),
            ("nominal speed infinite", |i| {
                i.nominal_v[3] = f64::NEG_INFINITY
            }),
            ("no leader samples", |i| i.leader_v.clear()),
            ("sample step 0", |i| i.sample_dt_s = 0.0),
            ("gear out of range", |i| i.gear = 99),
        ];
        for (name, spoil) in cases {
            let mut inst = steady_instance();
            spoil(&mut inst);
            let res = qp.solve(&inst, &road);
            assert_eq!(res.status, QpStatus::BadInput, "{name}");
            assert!(res.plan.is_none(), "{name}");
        }
        // The solver is still usable afterwards.
        assert!(qp.solve(&steady_instance(), &road).status.usable());
    }

    #[test]
    fn a_climb_longer_than_the_horizon_behind_a_leader_far_ahead_has_a_plan() {
        // A 40 t truck at 17.5 m/s at the foot of a 5 % climb (22 kN of grade and rolling
        // resistance against about 17 kN at full power at that speed: it crawls up at about
        // 13 m/s), the leader 118 m ahead at 17.9 m/s, drafting on, and the nominal profile
        // the speed now held (as without a plan). Every constraint can be kept: drive at full
        // traction, fall behind, no bound is near. So every solver path must return a plan;
        // linearised at 17.5 m/s throughout, the QP's truck decelerated at the power limit of
        // 17.5 m/s all the way up and its planned speed reached zero (Infeasible).
        let climb = RoadBuilder::new("climb", 10.0)
            .flat(100.0)
            .ramp(6000.0, 0.05)
            .build();
        let p = presets::vecto40t();
        let (v0, v_lead, gap) = (17.5, 17.9, 118.0);
        let samples = 151;
        let s0 = 150.0;
        let lead: Vec<f64> = (0..samples).map(|k| s0 + gap + v_lead * k as f64).collect();
        let inst = QpInstance {
            v0,
            s0,
            gear: p.shift.initial_gear(&p, v0),
            u_prev_n: p.max_traction_force(v0),
            sample_dt_s: 1.0,
            leader_rear_s: lead.clone(),
            leader_v: vec![v_lead; samples],
            leader_safe_s: lead,
            nominal_v: vec![v0; samples],
        };
        let cfg = crate::mpc::MpcConfig {
            drafting: Some(crate::vehicle::Drafting::default()),
            ..crate::mpc::MpcConfig::default()
        };
        for stagewise in [true, false] {
            let mut qp = MpcQp::new(cfg.grid(), cfg.qp_settings(), p.clone());
            qp.set_stagewise_first(stagewise);
            let res = qp.solve(&inst, &climb);
            assert!(
                res.status.usable(),
                "stagewise {stagewise}: {:?}",
                res.status
            );
            let plan = res.plan.expect("a plan");
            // Nothing binds but traction: no slack, and the truck climbs at full power.
            assert!(plan.max_slack_m < 1e-6, "slack {}", plan.max_slack_m);
            let full = p.max_traction_force(v0);
            assert!(
                plan.traction_n[0] > 0.95 * full,
                "stagewise {stagewise}: {} N of {full} N",
                plan.traction_n[0]
            );
        }
    }
}
