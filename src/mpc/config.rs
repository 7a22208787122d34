//! MPC settings: [`MpcConfig`], its defaults and its validation.

use serde::{Deserialize, Serialize};

use crate::check::{self, FieldError};

use super::qp::{Grid, MpcWeights, QpSettings};
use crate::follow::safety::{guaranteed_decel, stopping_gap};
use crate::vehicle::{Drafting, TruckParams};

/// More grid steps than this are refused: far above the thesis' 150, a QP this size no longer
/// solves within a control step.
const MAX_GRID_STEPS: f64 = 2000.0;

/// MPC settings, as carried by scenario files (`[follower.mpc]` or similar).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Desired bumper-to-bumper gap [m] (thesis: 24 m).
    pub desired_gap_m: f64,
    /// Safe distance as a fraction of the desired gap: the QP's soft minimum gap and the
    /// threshold of the emergency law.
    pub min_gap_fraction: f64,
    /// Length added to the radar gap to get the leader's (front bumper) position [m].
    pub leader_length_m: f64,
    /// Horizon [s] (thesis: 150 steps of 1 s).
    pub horizon_s: f64,
    /// Step of the fine part of the grid [s].
    pub dt_s: f64,
    /// Length of the fine part [s]; after it steps are `coarse_dt_s`.
    pub fine_horizon_s: f64,
    /// Step of the coarse part [s]; equal to `dt_s` for the full-resolution QP.
    pub coarse_dt_s: f64,
    /// Time between QP solves [s]; the first planned forces are held in between.
    pub solve_interval_s: f64,
    /// Time from the measurements a regular solve uses to the start of its plan [s], at most
    /// `solve_interval_s` (0: the plan applies at once). See the module docs.
    pub solve_latency_s: f64,
    /// Event-triggered re-planning: the longest a plan is followed without a new solve [s]; 0
    /// (the default): solve every `solve_interval_s`. Above 0 a regular solve is skipped, and
    /// the plan's forces for that time applied instead, while the radar and GPS stay in the
    /// plan's tube: the leader's speed within `replan_speed_tube_mps` of the prediction the
    /// plan was made for, the own speed within it of the planned speed, and the gap within
    /// `replan_gap_tube_m` of the planned gap. At least `solve_interval_s`, less than
    /// `horizon_s`.
    pub replan_max_interval_s: f64,
    /// Speed half-width of the plan's tube [m/s]. 0.15, about one sigma of the radar's speed
    /// noise: the 4 sigma of `stale_plan_speed_mps` let the follower drive an old plan 0.5 m/s
    /// off and cost 0.6 % fuel on long_haul_lacc.
    pub replan_speed_tube_mps: f64,
    /// Gap half-width of the plan's tube [m] (0.3, three sigma of the radar's gap noise).
    pub replan_gap_tube_m: f64,
    /// A plan built with a latency is dropped, and the QP solved at once, when the radar at the
    /// plan's start shows the leader's speed off the plan's prediction by more than this [m/s]
    /// (4 sigma of the radar's speed noise)...
    pub stale_plan_speed_mps: f64,
    /// ... or the gap off the plan's start gap by more than this [m].
    pub stale_plan_gap_m: f64,
    /// Legal speed limit of the follower [m/s] (EU truck limiter 90 km/h).
    pub v_max_mps: f64,
    pub weights: MpcWeights,
    /// How long a lost radar target is replaced by the propagated prediction [s].
    pub dropout_hold_s: f64,
    /// The hardest the vehicle ahead may brake [m/s^2]: while the radar is blind it is assumed to
    /// brake this hard since it was last seen (0: trust the prediction), and the QP's minimum
    /// gap grows to the gap from which the follower stops behind such a stop (see
    /// [`MpcConfig::braking_gap_m`]; 0: the fixed safe gap only). Default 8: a car's emergency
    /// stop on dry asphalt, the hardest braking of the stress campaign.
    #[serde(alias = "dropout_leader_decel_mps2")]
    pub leader_max_decel_mps2: f64,
    /// Keep the braking gap ([`MpcConfig::braking_gap_m`]) as the QP's minimum gap where it
    /// exceeds the safe gap. Off by default: for a 40 t truck at 80 km/h behind an 8 m/s^2 stop
    /// it is about 23.5 m, nearly the 24 m desired gap, and it cost 7.9 % fuel with constant
    /// speed and 4.7 % with the predictor on long_haul_lacc (the gap can no longer shrink
    /// towards the safe gap on hills). The stress campaign's follower keeps it: with it, 0
    /// avoidable collisions in 2000 hostile runs; without it, heavy or brake-faded followers at
    /// 24 m hit leaders stopping at 7-8 m/s^2.
    pub braking_gap: bool,
    /// Time from the leader starting to brake to the follower braking [s]: the hard-braking
    /// detector's window (0.3 s, see `mpc::safety`) plus one control step.
    pub brake_reaction_s: f64,
    /// Over this first part of the horizon [s] the minimum-gap constraint holds against a
    /// leader that may decelerate harder than predicted: as a truck coasting in gear (engine
    /// drag, no traction) on the grade ahead, and at least at `robust_min_decel_mps2`. After it
    /// the bound follows the prediction shifted by the position lost so far. 0: trust the
    /// prediction. The economic cost always uses the prediction.
    pub robust_horizon_s: f64,
    pub robust_min_decel_mps2: f64,
    /// How far a predicted slowdown is trusted against the predictor's uncertainty band
    /// (`Trajectory::std`, only the ensemble gives one): the change d < 0 from the leader's speed
    /// now is scaled by `d^2 / (d^2 + band_shrink_fall std^2)`, so a change inside the band fades
    /// towards the constant-speed prediction (see `mpc::band`). 0: use it as it is.
    pub band_shrink_fall: f64,
    /// The same for a predicted speed-up (d > 0). Larger than for slowdowns because a false
    /// speed-up costs more: the follower pulls for it and brakes the bought speed away when
    /// the gap closes, while after a false slowdown it only pulls again what it coasted
    /// (`mpc::band`).
    pub band_shrink_rise: f64,
    /// Deceleration when the target is lost for longer than the hold at close range [m/s^2].
    pub lost_target_decel_mps2: f64,
    /// Deceleration to a stop while the radar reports itself blind and no leader is tracked
    /// [m/s^2]: anything may have entered the lane unseen (a minimal-risk stop, below the
    /// 4 m/s^2 UN R157 allows for one). Enough to stop within the radar range from 90 km/h
    /// (25^2 / (2 x 250) = 1.25) and to stay clear of a car cutting in 30 m ahead 9.5 m/s slower
    /// (9.5^2 / (2 x 30) = 1.5).
    pub blind_decel_mps2: f64,
    /// A target last seen farther than this [m] was lost by range (the follower fell behind),
    /// not by a sensor fault: then the follower drives on towards `v_max_mps` to catch up.
    pub lost_far_gap_m: f64,
    /// The emergency law also takes over when stopping behind the leader (braking at its
    /// measured deceleration) needs more than this deceleration [m/s^2].
    pub emergency_trigger_decel_mps2: f64,
    /// Gains of the emergency gap law: on gap error [1/s^2] and relative speed [1/s].
    pub emergency_k_gap: f64,
    pub emergency_k_speed: f64,
    /// Gap at which the emergency law aims to have matched the leader's speed [m].
    pub emergency_floor_m: f64,
    /// The emergency law hands back to the QP once the gap exceeds the safe distance by this [m].
    pub emergency_exit_margin_m: f64,
    /// Clarabel iteration limit and tolerance.
    pub max_iter: u32,
    pub tolerance: f64,
    /// Iterative refinement of clarabel's KKT solves (see [`QpSettings::refine_kkt`]).
    pub refine_kkt: bool,
    /// Solve with the stage-wise interior point first (see [`QpSettings::stagewise`]), the
    /// default: 3.3x faster than clarabel on the recorded instances with the same optimum;
    /// false: clarabel only, the reference path.
    pub stagewise: bool,
    /// Gap-dependent drag in the prediction model (set from the scenario's `[sim] drafting`,
    /// not a `[mpc]` key; None: constant drag).
    #[serde(skip)]
    pub drafting: Option<Drafting>,
}

/// The structure-exploiting variant: 1 s steps over the first 20 s, where the applied force and
/// the safety constraint live, 3 s steps after, for the hills and the leader's slow speed
/// changes (64 steps instead of 150), solved to 1e-6 without iterative refinement (half the
/// time of a refined solve, see [`QpSettings::refine_kkt`]).
impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            desired_gap_m: crate::limits::DEFAULT_DESIRED_GAP_M,
            min_gap_fraction: crate::limits::SAFE_GAP_FRACTION,
            leader_length_m: 0.0,
            horizon_s: 150.0,
            dt_s: 1.0,
            fine_horizon_s: 20.0,
            coarse_dt_s: 3.0,
            solve_interval_s: 1.0,
            replan_max_interval_s: 0.0,
            replan_speed_tube_mps: 0.15,
            replan_gap_tube_m: 0.3,
            solve_latency_s: 0.0,
            stale_plan_speed_mps: 0.5,
            stale_plan_gap_m: 1.0,
            v_max_mps: 25.0,
            weights: MpcWeights::default(),
            dropout_hold_s: 8.0,
            leader_max_decel_mps2: 8.0,
            braking_gap: false,
            brake_reaction_s: 0.4,
            robust_horizon_s: 4.0,
            robust_min_decel_mps2: 0.3,
            band_shrink_fall: 0.0,
            band_shrink_rise: 3.0,
            lost_target_decel_mps2: 0.5,
            blind_decel_mps2: 2.0,
            lost_far_gap_m: 100.0,
            emergency_trigger_decel_mps2: 2.0,
            emergency_k_gap: 0.2,
            emergency_k_speed: 1.0,
            emergency_floor_m: 2.0,
            emergency_exit_margin_m: 2.0,
            max_iter: 60,
            tolerance: 1e-6,
            refine_kkt: false,
            stagewise: true,
            drafting: None,
        }
    }
}

impl MpcConfig {
    /// The plain formulation: the thesis' 150 uniform steps of 1 s, solved to clarabel's default
    /// tolerance (1e-8) with its default iterative refinement, by clarabel alone (the reference
    /// path). The reference the default config
    /// is measured against (fuel within 0.1 %, tests/mpc.rs).
    pub fn full_resolution() -> MpcConfig {
        MpcConfig {
            fine_horizon_s: 150.0,
            coarse_dt_s: 1.0,
            tolerance: 1e-8,
            refine_kkt: true,
            stagewise: false,
            ..MpcConfig::default()
        }
    }

    /// The QP's parameters.
    pub fn qp_settings(&self) -> QpSettings {
        QpSettings {
            desired_gap_m: self.desired_gap_m,
            min_gap_m: self.safe_gap_m(),
            v_max_mps: self.v_max_mps,
            weights: self.weights.clone(),
            max_iter: self.max_iter,
            tolerance: self.tolerance,
            refine_kkt: self.refine_kkt,
            stagewise: self.stagewise,
            drafting: self.drafting,
        }
    }

    pub fn safe_gap_m(&self) -> f64 {
        self.min_gap_fraction * self.desired_gap_m
    }

    /// Smallest gap [m] from which a follower with `params` at `v_own_mps`, braking at its
    /// hardest after `brake_reaction_s`, stops `emergency_floor_m` behind a leader at
    /// `v_lead_mps` that brakes at `leader_max_decel_mps2` from now: the gap a heavy or
    /// brake-faded truck must keep, which no fixed safe gap gives (see
    /// [`crate::follow::safety::stopping_gap`]). 0 when `braking_gap` is off or
    /// `leader_max_decel_mps2` is 0.
    pub fn braking_gap_m(&self, params: &TruckParams, v_own_mps: f64, v_lead_mps: f64) -> f64 {
        if !self.braking_gap || self.leader_max_decel_mps2 <= 0.0 {
            return 0.0;
        }
        stopping_gap(
            v_own_mps,
            v_lead_mps,
            self.brake_reaction_s,
            guaranteed_decel(params),
            self.leader_max_decel_mps2,
        ) + self.emergency_floor_m
    }

    pub fn grid(&self) -> Grid {
        Grid::new(
            self.horizon_s,
            self.dt_s,
            self.fine_horizon_s,
            self.coarse_dt_s,
        )
    }

    /// Checks ranges; the error names the field without the section (callers add it with
    /// [`FieldError::within`]), weights as `weights.<name>`.
    pub fn validate(&self) -> Result<(), FieldError> {
        check::positive("desired_gap_m", self.desired_gap_m)?;
        check::positive("horizon_s", self.horizon_s)?;
        check::positive("dt_s", self.dt_s)?;
        check::positive("coarse_dt_s", self.coarse_dt_s)?;
        check::positive("solve_interval_s", self.solve_interval_s)?;
        check::positive("v_max_mps", self.v_max_mps)?;
        check::positive("tolerance", self.tolerance)?;
        for (name, v) in [
            ("leader_length_m", self.leader_length_m),
            ("fine_horizon_s", self.fine_horizon_s),
            ("solve_latency_s", self.solve_latency_s),
            ("stale_plan_speed_mps", self.stale_plan_speed_mps),
            ("stale_plan_gap_m", self.stale_plan_gap_m),
            ("replan_speed_tube_mps", self.replan_speed_tube_mps),
            ("replan_gap_tube_m", self.replan_gap_tube_m),
            ("dropout_hold_s", self.dropout_hold_s),
            ("leader_max_decel_mps2", self.leader_max_decel_mps2),
            ("brake_reaction_s", self.brake_reaction_s),
            ("robust_horizon_s", self.robust_horizon_s),
            ("robust_min_decel_mps2", self.robust_min_decel_mps2),
            ("band_shrink_fall", self.band_shrink_fall),
            ("band_shrink_rise", self.band_shrink_rise),
            ("lost_target_decel_mps2", self.lost_target_decel_mps2),
            ("blind_decel_mps2", self.blind_decel_mps2),
            ("lost_far_gap_m", self.lost_far_gap_m),
            (
                "emergency_trigger_decel_mps2",
                self.emergency_trigger_decel_mps2,
            ),
            ("emergency_k_gap", self.emergency_k_gap),
            ("emergency_k_speed", self.emergency_k_speed),
            ("emergency_floor_m", self.emergency_floor_m),
            ("emergency_exit_margin_m", self.emergency_exit_margin_m),
        ] {
            check::non_negative(name, v)?;
        }
        check::ensure(
            self.solve_latency_s <= self.solve_interval_s,
            "solve_latency_s",
            || {
                format!(
                    "must not exceed solve_interval_s = {}, got {}",
                    self.solve_interval_s, self.solve_latency_s
                )
            },
        )?;
        check::ensure(
            self.replan_max_interval_s == 0.0
                || (self.replan_max_interval_s >= self.solve_interval_s
                    && self.replan_max_interval_s < self.horizon_s),
            "replan_max_interval_s",
            || {
                format!(
                    "must be 0 (off) or in [solve_interval_s = {}, horizon_s = {}), got {}",
                    self.solve_interval_s, self.horizon_s, self.replan_max_interval_s
                )
            },
        )?;
        check::ensure(
            self.min_gap_fraction > 0.0 && self.min_gap_fraction < 1.0,
            "min_gap_fraction",
            || format!("must be in (0, 1), got {}", self.min_gap_fraction),
        )?;
        let steps = self.horizon_s / self.dt_s.min(self.coarse_dt_s);
        check::ensure(steps <= MAX_GRID_STEPS, "horizon_s", || {
            format!("gives {steps} steps of dt_s, more than {MAX_GRID_STEPS}")
        })?;
        self.weights.validate().map_err(|e| e.within("weights"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::presets;

    #[test]
    fn the_braking_gap_is_off_by_default_and_on_asks_a_heavy_truck_for_more_than_the_safe_gap() {
        let p = presets::vecto40t();
        let v = 80.0 / 3.6;
        let off = MpcConfig::default();
        assert_eq!(off.braking_gap_m(&p, v, v), 0.0);
        let on = MpcConfig {
            braking_gap: true,
            ..MpcConfig::default()
        };
        // Behind an 8 m/s^2 stop a truck that brakes at about 0.6 g needs the difference of the
        // two stopping distances plus its reaction distance: well above the 12 m safe gap.
        let a_own = crate::follow::safety::guaranteed_decel(&p);
        let expected = v * on.brake_reaction_s + v * v / (2.0 * a_own) - v * v / (2.0 * 8.0);
        let gap = on.braking_gap_m(&p, v, v);
        assert!(gap > on.safe_gap_m(), "{gap}");
        assert!(
            (gap - on.emergency_floor_m - expected).abs() < 0.5,
            "{gap} vs {expected}"
        );
    }

    #[test]
    fn a_negative_band_shrink_is_refused_with_its_name() {
        let bad = MpcConfig {
            band_shrink_rise: -1.0,
            ..MpcConfig::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("band_shrink_rise"), "{e}");
        assert!(MpcConfig::default().validate().is_ok());
    }
}
