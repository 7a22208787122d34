//! The predictor + MPC follower ([`MpcFollower`]) of one truck among traffic, restarted with a
//! fresh predictor whenever the radar target changes (a cut-in, or the leader leaving the lane):
//! what the predictor learned about one vehicle says nothing about the next. With nothing ahead
//! in radar range the truck cruises (CC with downhill speed control); with the radar blind and
//! nothing tracked it stops ([`super::safety::blind_stop`]).
//!
//! A target that is itself an MPC follower (a platoon member behind another, when the traffic
//! simulator knows who drives whom) may get its own predictor
//! ([`RetargetingMpc::with_predictor_behind_mpc`]): the CC/LACC predictors fit the structure of
//! those controllers, which an MPC truck does not have (issue 12).

use std::sync::Arc;

use super::{FollowerController, FollowerInput};
use crate::control::{self, ControllerKind, SetSpeeds, TargetController};
use crate::mpc::{MpcConfig, MpcFollower};
use crate::predict;
use crate::predict::following::{FollowingBound, FollowingSignal};
use crate::predict::prior_fallback::UntrainedFallback;
use crate::road::Road;
use crate::vehicle::{Command, Truck, TruckParams};

pub struct RetargetingMpc {
    predictor: String,
    /// The predictor for a target that is an MPC follower (None: `predictor`).
    predictor_behind_mpc: Option<String>,
    config: MpcConfig,
    road: Arc<Road>,
    params: TruckParams,
    follower: Option<MpcFollower>,
    cruise: Box<dyn TargetController>,
    /// Wall time of every QP solve of the followers this truck had before the current one [ms].
    past_solve_times_ms: Vec<f64>,
    /// Plans solved with a latency that the radar contradicted at their start (past followers).
    past_stale_plans: u32,
    /// Control steps on the MPC's safety law (all followers).
    fallback_steps: u32,
    /// Time the leader predictor had learned enough to be trusted (all followers) [s].
    trained_s: f64,
    /// When set, every new predictor is bounded by the vehicle ahead of the target
    /// (`predict::following`).
    following: Option<FollowingSignal>,
    /// What every new predictor answers until it is trained.
    until_trained: UntrainedFallback,
    /// The truck's own cruise speeds (the truck prior's first guess of a leader's).
    own_speeds: SetSpeeds,
}

impl RetargetingMpc {
    /// Fails at once (not at the first radar target) when `predictor` is not a known name
    /// (`predict::PREDICTOR_NAMES`).
    pub fn new(
        predictor: &str,
        config: MpcConfig,
        cruise: SetSpeeds,
        road: Arc<Road>,
        params: TruckParams,
    ) -> Result<RetargetingMpc, String> {
        predict::make(predictor, Arc::clone(&road))?;
        Ok(RetargetingMpc {
            predictor: predictor.to_string(),
            predictor_behind_mpc: None,
            config,
            road,
            params,
            follower: None,
            cruise: control::make(ControllerKind::Cc, cruise),
            past_solve_times_ms: Vec::new(),
            past_stale_plans: 0,
            fallback_steps: 0,
            trained_s: 0.0,
            following: None,
            until_trained: UntrainedFallback::default(),
            own_speeds: cruise,
        })
    }

    /// What every later predictor answers until it is trained (default: the truck prior).
    pub fn with_until_trained(mut self, fallback: UntrainedFallback) -> RetargetingMpc {
        self.until_trained = fallback;
        self
    }

    /// Predicts a target that is an MPC follower with `predictor` (see
    /// [`RetargetingMpc::retarget_behind`]); fails when it is not a known name.
    pub fn with_predictor_behind_mpc(mut self, predictor: &str) -> Result<RetargetingMpc, String> {
        predict::make(predictor, Arc::clone(&self.road))?;
        self.predictor_behind_mpc = Some(predictor.to_string());
        Ok(self)
    }

    /// A new radar target (`Some(leader length [m])`) or none; the new follower's regular
    /// solves are at `solve_phase_s + k * solve_interval_s` (see `MpcFollower::set_solve_phase`).
    pub fn retarget(&mut self, leader_length_m: Option<f64>, solve_phase_s: f64) {
        self.retarget_behind(leader_length_m, solve_phase_s, false);
    }

    /// [`RetargetingMpc::retarget`], told whether the new target is an MPC follower.
    pub fn retarget_behind(
        &mut self,
        leader_length_m: Option<f64>,
        solve_phase_s: f64,
        target_is_mpc: bool,
    ) {
        self.retire_follower();
        let name = match &self.predictor_behind_mpc {
            Some(name) if target_is_mpc => name,
            _ => &self.predictor,
        };
        self.follower = leader_length_m.map(|len| {
            let config = MpcConfig {
                leader_length_m: len,
                ..self.config.clone()
            };
            let mut predictor = predict::make_for_follower(
                name,
                Arc::clone(&self.road),
                self.until_trained,
                &self.params,
                self.own_speeds,
            )
            .expect("checked at construction");
            if let Some(signal) = &self.following {
                signal.set(None);
                predictor = Box::new(FollowingBound::new(predictor, signal.clone()));
            }
            let mut f = MpcFollower::new(config, predictor, Arc::clone(&self.road), &self.params);
            f.set_solve_phase(solve_phase_s);
            f
        });
    }

    /// Bounds the predictions of every later target by the vehicle ahead of it, which the host
    /// sets in `signal` (`predict::following`).
    pub fn set_following_signal(&mut self, signal: FollowingSignal) {
        self.following = Some(signal);
    }

    /// Keeps the current follower's statistics and drops it (the truck cruises until the next
    /// [`RetargetingMpc::retarget`]); at the end of a run, before reading the statistics.
    pub fn retire_follower(&mut self) {
        if let Some(f) = self.follower.take() {
            self.past_solve_times_ms
                .extend_from_slice(f.solve_times_ms());
            self.past_stale_plans += f.stale_plans();
        }
    }

    /// Control periods per solve interval: the number of distinct solve phases.
    pub fn solve_phases(&self, control_period_s: f64) -> usize {
        ((self.config.solve_interval_s / control_period_s).round() as usize).max(1)
    }

    /// The MPC follower of the current radar target, if any.
    pub fn follower(&self) -> Option<&MpcFollower> {
        self.follower.as_ref()
    }

    pub fn has_pending_solve(&self) -> bool {
        self.follower
            .as_ref()
            .is_some_and(|f| f.has_pending_solve())
    }

    /// Runs the current follower's pending QP solve (see `MpcConfig::solve_latency_s`), if any.
    pub fn solve_pending(&mut self) {
        if let Some(f) = &mut self.follower {
            f.solve_pending();
        }
    }

    /// QP solves of all followers so far.
    pub fn solves(&self) -> usize {
        self.past_solve_times_ms.len()
            + self
                .follower
                .as_ref()
                .map_or(0, |f| f.solve_times_ms().len())
    }

    /// Wall time of the QP solves of the retired followers [ms] (see
    /// [`RetargetingMpc::retire_follower`]).
    pub fn solve_times_ms(&self) -> &[f64] {
        &self.past_solve_times_ms
    }

    /// Stale plans of all followers (see `MpcFollower::stale_plans`).
    pub fn stale_plans(&self) -> u32 {
        self.past_stale_plans + self.follower.as_ref().map_or(0, |f| f.stale_plans())
    }

    pub fn fallback_steps(&self) -> u32 {
        self.fallback_steps
    }

    pub fn trained_s(&self) -> f64 {
        self.trained_s
    }
}

impl FollowerController for RetargetingMpc {
    fn name(&self) -> &'static str {
        "mpc"
    }

    fn command(&mut self, input: &FollowerInput, truck: &Truck, road: &Road, dt: f64) -> Command {
        let Some(f) = &mut self.follower else {
            if input.radar.blind {
                return super::safety::blind_stop(truck, road, self.config.blind_decel_mps2);
            }
            return self.cruise.command(truck, road, input.t, dt);
        };
        let cmd = f.command(input, truck, road, dt);
        if f.status().fallback.is_some() {
            self.fallback_steps += 1;
        }
        if f.predictor().is_trained() {
            self.trained_s += dt;
        }
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::follow::test_support::{flat_road, input, truck_at};
    use crate::vehicle::presets;

    const V: f64 = 22.0;

    fn brain(road: &Arc<Road>) -> RetargetingMpc {
        let speeds = SetSpeeds {
            v_cc: V,
            v_dhsc: V + 1.0,
        };
        let params = presets::by_name("vecto40t").unwrap();
        RetargetingMpc::new(
            "constant",
            MpcConfig::default(),
            speeds,
            Arc::clone(road),
            params,
        )
        .unwrap()
    }

    /// Commands 3 s behind a leader 40 m ahead at the same speed.
    fn follow(b: &mut RetargetingMpc, road: &Road) {
        let truck = truck_at(V);
        for k in 0..30 {
            let mut i = input(V, Some((40.0, 0.0)));
            i.t = 0.1 * k as f64;
            b.command(&i, &truck, road, 0.1);
        }
    }

    #[test]
    fn an_unknown_predictor_fails_at_construction() {
        let road = Arc::new(flat_road());
        let params = presets::by_name("vecto40t").unwrap();
        let made = RetargetingMpc::new(
            "oracle",
            MpcConfig::default(),
            SetSpeeds::default(),
            road,
            params,
        );
        assert!(made.is_err());
    }

    #[test]
    fn cruises_until_a_target_and_again_after_it_leaves() {
        let road = Arc::new(flat_road());
        let mut b = brain(&road);
        let truck = truck_at(V - 2.0);
        let mut cc = control::make(
            ControllerKind::Cc,
            SetSpeeds {
                v_cc: V,
                v_dhsc: V + 1.0,
            },
        );
        let cmd = b.command(&input(V - 2.0, None), &truck, &road, 0.1);
        assert_eq!(cmd, cc.command(&truck, &road, 0.0, 0.1));
        assert!(b.follower().is_none());
        b.retarget(Some(16.5), 0.0);
        assert!(b.follower().is_some());
        b.retarget(None, 0.0);
        assert!(b.follower().is_none());
    }

    #[test]
    fn a_target_that_is_an_mpc_follower_gets_the_predictor_for_one() {
        let road = Arc::new(flat_road());
        assert!(brain(&road).with_predictor_behind_mpc("oracle").is_err());
        let mut b = brain(&road).with_predictor_behind_mpc("learned").unwrap();
        let name = |b: &RetargetingMpc| b.follower().unwrap().predictor().name();
        b.retarget_behind(Some(16.5), 0.0, true);
        assert_eq!(name(&b), "learned");
        b.retarget_behind(Some(16.5), 0.0, false);
        assert_eq!(name(&b), "constant");
        // Without the option every target gets the truck's predictor.
        let mut plain = brain(&road);
        plain.retarget_behind(Some(16.5), 0.0, true);
        assert_eq!(name(&plain), "constant");
    }

    #[test]
    fn a_new_target_gets_a_fresh_follower_and_the_old_one_s_solves_are_kept() {
        let road = Arc::new(flat_road());
        let mut b = brain(&road);
        b.retarget(Some(16.5), 0.0);
        follow(&mut b, &road);
        let first = b.solves();
        // One solve per solve interval over 3 s (the first at once).
        let interval = MpcConfig::default().solve_interval_s;
        assert!(first as f64 >= (3.0 / interval).floor(), "{first} solves");
        assert_eq!(b.follower().unwrap().config().leader_length_m, 16.5);

        b.retarget(Some(4.5), 0.0);
        let f = b.follower().unwrap();
        assert!(
            f.solve_times_ms().is_empty(),
            "the follower was not rebuilt"
        );
        assert_eq!(f.config().leader_length_m, 4.5);
        assert_eq!(b.solves(), first);
        assert_eq!(b.solve_times_ms().len(), first);
        follow(&mut b, &road);
        b.retire_follower();
        assert!(b.follower().is_none());
        assert!(b.solve_times_ms().len() > first);
    }
}
