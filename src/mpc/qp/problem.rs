//! The QP's matrices: variables, constraints and cost of one instance.
//!
//! Dynamics (equalities), linearised around a nominal speed profile `vbar` (the previous plan,
//! shifted) with the road angle taken as the mean grade between the nominal positions:
//!
//! `m (v_{k+1} - v_k) = h_k (Fp_k - B_k - k_a (2 vbar_m v_m - vbar_m^2) - k_r cos a_k - k_g sin a_k)`
//! with `v_m = (v_k + v_{k+1}) / 2` (trapezoidal drag), and `p_{k+1} = p_k + h_k v_m`.
//!
//! With drafting (`QpSettings::drafting`) the drag is `k_a r(gap_k) v^2`, `r` the c_D ratio at
//! the gap at the start of the interval, linearised around the nominal gap `gbar_k` (the
//! leader's predicted rear minus the nominal position) as well as the nominal speed:
//! `k_a (r(gbar) (2 vbar v_m - vbar^2) + r'(gbar) vbar^2 (gap_k - gbar_k))`, still linear in the
//! variables (gap = d_des - z), so a shorter gap lowers the traction the plan needs.
//!
//! Inequalities: force limits at the nominal speeds, `-D <= Fp <= max_traction_force` with `D`
//! the engine drag (motoring torque) force in the gear the shift strategy would pick, `0 <= B <=
//! max_brake_force`, `0 <= v <= v_max`, and the soft minimum gap `leader_safe_k - s0 - p_k >=
//! d_min - e_k`.
//!
//! Cost (every running term weighted by its step length, so a coarse grid approximates the same
//! integral):
//! - fuel: `w_fuel h (lin Fp + quad Fp^2)`, the truck's fuel map fitted per stage in the gear at
//!   the nominal speed (`qp::fuel_price`; with `fuel_price = "work"` engine work `h Fp vbar`),
//!   from the engine drag `Fp = -D` (fuel cut-off) up: the fuel map is close to one line in torque from the motoring torque to the
//!   loads a truck cruises at (a Willans line; at zero torque it burns the fuel of overcoming its
//!   own friction, `vehicle::fuel_map`), so holding zero torque instead of coasting on the drag
//!   costs fuel, and braking beyond the drag (`B`) saves none;
//! - braking: `w_brake h B vbar` (dissipated work) plus a small quadratic term;
//! - gap: `w_gap h trust(tau) (gap - d_des)^2 = w_gap h trust z^2`, with the trust in the leader
//!   prediction `1 / (1 + tau / gap_trust_s)` fading over the horizon;
//! - smoothness of the net force `u = Fp - B`: `w_smooth (u_k - u_{k-1})^2 / h`, the first
//!   term against the force applied last;
//! - slack: `w_slack_lin h e + w_slack_quad h e^2`;
//! - terminal: `w_terminal_speed (v_N - v_leader,N)^2 + w_terminal_gap (gap_N - d_des)^2`.

use serde::{Deserialize, Serialize};

use crate::check::{self, FieldError};
use crate::road::Road;

use super::fuel_price::{ForcePrice, FuelPrice};
use super::grid::{OnGrid, QpInstance};
use super::MpcQp;

pub(super) const FP: usize = 0;
pub(super) const BR: usize = 1;
pub(super) const V: usize = 2;
pub(super) const Z: usize = 3;
/// Slack slot (full problem only).
pub(super) const E: usize = 4;

/// Which of the two problems a solver holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Layout {
    /// The full problem: soft minimum gap with its slack variable, all bounds. Otherwise the
    /// fast one: hard minimum gap, no slack, no `B <= B_max`, no `v >= 0`.
    pub(super) full: bool,
}

impl Layout {
    pub(super) const FAST: Layout = Layout { full: false };
    pub(super) const FULL: Layout = Layout { full: true };

    /// Decision variables per interval.
    pub(super) fn nv(self) -> usize {
        if self.full {
            5
        } else {
            4
        }
    }

    /// Inequality rows per interval.
    pub(super) fn ni(self) -> usize {
        if self.full {
            8
        } else {
            5
        }
    }

    /// The minimum-gap row among an interval's inequality rows.
    pub(super) fn gap_row(self) -> usize {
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
    /// Per kJ of brake work: braking throws away energy bought with fuel earlier. 1: with the
    /// map's fuel price (whose unit is the fuel of a kJ of cruise work) a kJ braked away costs
    /// the fuel that bought it (0.3 priced it at a third of that). Measured with the map price,
    /// 0.3 -> 1 on long_haul_lacc: brake energy 55.4 -> 54.5 MJ with the predictor, 53.0 -> 52.1
    /// with perfect information, their fuel -0.19 / -0.15 %, constant speed +0.02 %; fraction of
    /// perfect 0.78 -> 0.81 (0.6: 0.79). Tuned there, on long_haul_cc and the zoo's tune logs.
    pub brake: f64,
    /// Quadratic brake force term [kJ / (kN^2 s)], keeps braking spread rather than peaky.
    pub brake_quad: f64,
    /// Gap deviation from the desired gap [kJ / (m^2 s)]: a 10 m error held for a minute costs
    /// 3 MJ, about two thirds of the traction work of that minute at 80 km/h. 0.25 gave
    /// long_haul_lacc 0.83 of the perfect-information saving (with `smooth` 4) but restored the
    /// gap after a cut-in more slowly, and the stress campaign's seed 10221 (a cut-in, then the
    /// new leader stopping at 7.6 m/s^2 ahead of a follower that brakes at 3) collided.
    pub gap: f64,
    /// Net force rate [kJ s / kN^2]. Each new prediction moves the plan a little; a stiff force
    /// rate keeps the follower from turning every such move into a traction pulse it later
    /// drags or brakes off (4 against 0.5: long_haul_lacc 0.66 -> 0.80 of the
    /// perfect-information saving, every mode's fuel lower; tuned there and on long_haul_cc).
    /// 8 gave 0.83 but also the collision of stress seed 10221 (see `gap`).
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
    /// 5 (session 23; 10 before): behind 75 zoo leaders (seed 1's tune part, seeds 4 and 5)
    /// every mode burns less (constant -0.22 %, predictor -0.29 %, perfect -0.33 % in the mean,
    /// the mean gap 1 m longer) and the predictor's saving over constant grows by 0.075 points;
    /// on 75 held-out logs (seed 1's holdout, seeds 2 and 3) -0.20 / -0.25 / -0.28 % and +0.05
    /// points. A follower that cares less where it will be a minute from now chases less of a
    /// gap a weaker truck loses up a climb anyway. 3 saved more in the mean but burnt 2.8 % more
    /// on one log.
    pub gap_trust_s: f64,
    /// How engine force is priced (see `qp::fuel_price`): `map` (the default) fuel from the
    /// truck's map, convex in force per gear; `work` the thesis' engine work `vbar Fp`.
    pub fuel_price: FuelPrice,
}

impl Default for MpcWeights {
    fn default() -> Self {
        MpcWeights {
            fuel: 1.0,
            brake: 1.0,
            brake_quad: 0.05,
            gap: 0.5,
            smooth: 4.0,
            regularisation: 1e-3,
            slack_lin: 1e5,
            slack_quad: 1e2,
            terminal_speed: 50.0,
            terminal_gap: 5.0,
            gap_trust_s: 5.0,
            fuel_price: FuelPrice::default(),
        }
    }
}

impl MpcWeights {
    /// Every weight finite and >= 0; the regularisation and the quadratic slack weight > 0,
    /// which makes the cost strictly convex in the traction and the slack (a unique optimum).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (name, v) in [
            ("fuel", self.fuel),
            ("brake", self.brake),
            ("brake_quad", self.brake_quad),
            ("gap", self.gap),
            ("smooth", self.smooth),
            ("terminal_speed", self.terminal_speed),
            ("terminal_gap", self.terminal_gap),
            ("gap_trust_s", self.gap_trust_s),
            ("slack_lin", self.slack_lin),
        ] {
            check::non_negative(name, v)?;
        }
        check::positive("regularisation", self.regularisation)?;
        check::positive("slack_quad", self.slack_quad)?;
        Ok(())
    }
}

/// Triplet collector; the order of pushes must not depend on the data.
#[derive(Default)]
pub(super) struct Triplets {
    pub(super) ij: Vec<(usize, usize)>,
    pub(super) v: Vec<f64>,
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

pub(super) struct Assembled {
    pub(super) p: Triplets,
    pub(super) a: Triplets,
    pub(super) q: Vec<f64>,
    pub(super) b: Vec<f64>,
}

/// Linearisation data per interval, derived from the nominal profile.
pub(super) struct Stage {
    pub(super) m: f64,
    pub(super) ka_vbar: f64,
    /// d drag / d gap at the start of the interval [kN/m] (0 without drafting or at k = 0,
    /// where the gap is measured).
    pub(super) drag_per_gap: f64,
    pub(super) const_force: f64,
    pub(super) vbar: f64,
    pub(super) f_max: f64,
    /// Engine drag force at the motoring torque [kN, >= 0]: `Fp >= -drag`.
    pub(super) drag: f64,
    /// Retarder plus service brake [kN].
    pub(super) b_max: f64,
    /// Price of `Fp` per second (`qp::fuel_price`).
    pub(super) price: ForcePrice,
}

impl MpcQp {
    pub(super) fn stages(&self, inst: &QpInstance, og: &OnGrid, road: &Road) -> Vec<Stage> {
        let p = &self.params;
        let g = &self.grid;
        let nominal = self.drivable_nominal(inst, og, road);
        let mut s = inst.s0;
        let mut out = Vec::with_capacity(g.steps());
        for k in 0..g.steps() {
            let (v_a, v_b) = (nominal[k], nominal[k + 1]);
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
            // Drafting: the ratio at the nominal gap, and its slope for k >= 1 (at k = 0 the
            // gap is the measured one, z_0 is not a variable).
            let gbar = og.leader_rear_s[k] - s;
            let (ratio, drag_per_gap) = match &self.settings.drafting {
                Some(d) => {
                    let slope = if k == 0 {
                        0.0
                    } else {
                        ka * vbar * vbar * d.ratio_behind_slope(gbar)
                    };
                    (d.ratio_behind(Some(gbar.max(0.0))), slope)
                }
                None => (1.0, 0.0),
            };
            out.push(Stage {
                m: p.m_tot(gear) / 1000.0,
                ka_vbar: ka * ratio * vbar,
                drag_per_gap,
                const_force: ka * ratio * vbar * vbar + drag_per_gap * gbar
                    - static_scale * (p.k_r() * cos_a + p.k_g() * sin_a) / 1000.0,
                vbar,
                f_max: p.max_traction_force(vbar) / 1000.0,
                drag: (-p.k_e(gear) * p.coast_torque(vbar, gear)).max(0.0) / 1000.0,
                b_max: p.max_brake_force(vbar) / 1000.0,
                price: self.pricer.price(p, gear, vbar),
            });
            s = s_next;
        }
        out
    }

    /// The linearisation speeds at the nodes: the instance's nominal speeds, capped by what the
    /// truck reaches at full traction from `v0` on the road ahead. A nominal profile above that
    /// (the last plan made before a long climb, or the speed now held over a climb) caps the
    /// traction at the power limit of a speed the truck cannot keep, so the QP's truck slows
    /// below the real one's crawl speed and, on a climb longer than the horizon, its planned
    /// speed reaches zero: the QP is infeasible, the safety law drives, and with no new plan
    /// the next nominal profile is as wrong (SUMO hilly20 behind a truck on the climb at 11.6
    /// km: 136 s without a plan).
    pub(super) fn drivable_nominal(&self, inst: &QpInstance, og: &OnGrid, road: &Road) -> Vec<f64> {
        let p = &self.params;
        let g = &self.grid;
        let mut out = Vec::with_capacity(g.steps() + 1);
        let (mut s, mut v_reach) = (inst.s0, inst.v0.max(0.0));
        out.push(og.nominal_v[0].max(0.0).min(v_reach));
        for k in 0..g.steps() {
            // Explicit Euler on the nonlinear model at full traction (the equilibrium speed on
            // a climb is stable, so the coarse 3 s steps settle on it rather than overshoot).
            let h = g.h[k];
            let gear = p.shift.initial_gear(p, v_reach);
            let accel = (p.max_traction_force(v_reach) - p.resistance_on(v_reach, road.slope(s)))
                / p.m_tot(gear);
            let next = (v_reach + h * accel).max(0.0);
            s += 0.5 * h * (v_reach + next);
            v_reach = next;
            out.push(og.nominal_v[k + 1].max(0.0).min(v_reach));
        }
        out
    }

    /// Weights of the gap error and of the speed error to the leader at node k + 1 (the
    /// terminal terms at the last node), per unit of `z^2` and `(v - v_leader)^2`.
    pub(super) fn node_weights(&self, k: usize) -> (f64, f64) {
        let g = &self.grid;
        let w = &self.settings.weights;
        let h = g.h[k];
        let trust = if w.gap_trust_s > 0.0 {
            1.0 / (1.0 + (g.tau[k] + 0.5 * h) / w.gap_trust_s)
        } else {
            1.0
        };
        let mut wg = w.gap * h * trust;
        let mut wv = 0.0;
        if k + 1 == g.steps() {
            wg += w.terminal_gap * trust;
            wv = w.terminal_speed;
        }
        (wg, wv)
    }

    /// Weight of the force-rate term `(u_k - u_{k-1})^2` (against the force applied last at k = 0).
    pub(super) fn smooth_weight(&self, k: usize) -> f64 {
        let (h, w) = (&self.grid.h, &self.settings.weights);
        if k == 0 {
            w.smooth / h[0]
        } else {
            w.smooth / (0.5 * (h[k - 1] + h[k]))
        }
    }

    /// The problem data of one layout.
    pub(super) fn assemble(
        &self,
        inst: &QpInstance,
        og: &OnGrid,
        st: &[Stage],
        lay: Layout,
    ) -> Assembled {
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
                if self.settings.drafting.is_some() {
                    // h drag_per_gap (d_des - z_k) on the left: -h dpg z_k, and the constant
                    // h dpg d_des moves to the right.
                    a.push(r_v, x(k - 1, Z), -h * sg.drag_per_gap);
                    b[r_v] -= h * sg.drag_per_gap * d_des;
                }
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
                    (&[(FP, -1.0)], sg.drag),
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
                    (&[(FP, -1.0)], sg.drag),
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
            q[x(k, FP)] += w.fuel * h * sg.price.lin;
            q[x(k, BR)] += w.brake * h * sg.vbar;
            p.push_sym(
                x(k, FP),
                x(k, FP),
                2.0 * (w.regularisation + w.fuel * sg.price.quad) * h,
            );
            p.push_sym(x(k, BR), x(k, BR), 2.0 * w.brake_quad * h);
            let (wg, wv) = self.node_weights(k);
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
                let ws = self.smooth_weight(0);
                let u_prev = inst.u_prev_n / 1000.0;
                for (i, &(si, ci)) in net.iter().enumerate() {
                    for &(sj, cj) in &net[i..] {
                        p.push_sym(x(0, si), x(0, sj), 2.0 * ws * ci * cj);
                    }
                    q[x(0, si)] += -2.0 * ws * ci * u_prev;
                }
            } else {
                let ws = self.smooth_weight(k);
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
}
