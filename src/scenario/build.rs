//! A scenario becomes runs: the leader with its target controller, the follower's start, its
//! controller (ACC or predictor + MPC) and its predictor. The commands (`crate::cmd`) and the
//! tests build every run through these, so a scenario means the same thing everywhere.

use std::sync::Arc;

use super::{FollowerKind, Scenario, ScenarioError};
use crate::control::{self, ControllerKind, LeaderModel};
use crate::follow::{FollowerController, GapAcc};
use crate::mpc::MpcFollower;
use crate::predict::{self, Predictor};
use crate::road::Road;
use crate::sim::{
    run_follower, run_leader_ahead_of, Behind, FollowerRun, FollowerStart, LeaderRun,
};
use crate::vehicle::Drafting;

impl Scenario {
    /// Runs the scenario's leader truck with target controller `kind`; `progress` gets the
    /// fraction of the distance driven.
    pub fn leader_run(&self, kind: ControllerKind, progress: impl FnMut(f64)) -> LeaderRun {
        self.leader_model_run(kind.into(), progress)
    }

    /// Runs the scenario's leader truck with design `model` and the scenario's `[leader.*]`
    /// tuning.
    pub fn leader_model_run(&self, model: LeaderModel, progress: impl FnMut(f64)) -> LeaderRun {
        self.leader_model_run_ahead_of(model, None, progress)
    }

    fn leader_model_run_ahead_of(
        &self,
        model: LeaderModel,
        behind: Option<Behind>,
        progress: impl FnMut(f64),
    ) -> LeaderRun {
        let mut controller = control::make_leader(model, self.speeds, &self.leader_tuning());
        run_leader_ahead_of(
            &self.road,
            self.leader_params.clone(),
            controller.as_mut(),
            self.road.start() + self.initial_gap(),
            self.leader_v0(),
            &self.clock,
            behind,
            progress,
        )
    }

    /// The scenario's leader driven again with `follower` (run behind the first leader run)
    /// behind it: its fuel with the follower's drafting gain (`crate::sim`, one fixed-point step).
    /// None with `[sim] drafting = false` (the leader's run is then the one reported) or a
    /// replayed leader (no truck model, no fuel).
    pub fn leader_run_ahead_of(&self, follower: &FollowerRun) -> Option<LeaderRun> {
        let model = match (&self.leader_log, self.raw.leader.controller) {
            (None, Some(model)) if self.raw.sim.drafting => model,
            _ => return None,
        };
        let drafting = Drafting::default();
        let behind = Behind {
            follower,
            drafting: &drafting,
        };
        Some(self.leader_model_run_ahead_of(model, Some(behind), |_| {}))
    }

    /// The leader with the scenario's own controller, or its recorded log replayed.
    pub fn scenario_leader_run(&self) -> LeaderRun {
        self.scenario_leader_run_with(|_| {})
    }

    /// [`Self::scenario_leader_run`] reporting progress.
    pub fn scenario_leader_run_with(&self, progress: impl FnMut(f64)) -> LeaderRun {
        match (&self.leader_log, self.raw.leader.controller) {
            (Some(log), _) => crate::replay::leader_run(log, &self.road, &self.clock),
            (None, Some(model)) => self.leader_model_run(model, progress),
            (None, None) => unreachable!("validated: a controller or a log"),
        }
    }

    pub fn follower_start(&self) -> FollowerStart {
        FollowerStart {
            params: self.follower_params.clone(),
            gap_m: self.initial_gap(),
            v0: self.leader_v0(),
            control_dt: self.raw.sim.control_dt_s,
            drafting: self.raw.sim.drafting.then(Drafting::default),
        }
    }

    /// Runs `controller` behind `leader` with the scenario's sensors and seed.
    pub fn follower_run(
        &self,
        leader: &LeaderRun,
        controller: &mut dyn FollowerController,
    ) -> FollowerRun {
        run_follower(
            &self.road,
            leader,
            &self.follower_start(),
            controller,
            &self.raw.sensor,
            self.raw.sim.seed,
            &self.clock,
        )
    }

    /// The predictor named by `follower.predictor`.
    pub fn predictor(&self, road: &Arc<Road>) -> Result<Box<dyn Predictor>, ScenarioError> {
        let made = predict::make_for_follower(
            &self.raw.follower.predictor,
            road.clone(),
            self.raw.follower.until_trained,
            &self.follower_params,
            self.speeds,
        );
        made.map_err(|message| ScenarioError::Invalid {
            file: self.file.clone(),
            field: "follower.predictor".into(),
            message,
        })
    }

    /// An MPC follower for the follower truck with the scenario's `[mpc]`, fed by `predictor`.
    pub fn mpc_follower(&self, predictor: Box<dyn Predictor>, road: &Arc<Road>) -> MpcFollower {
        MpcFollower::new(
            self.mpc.clone(),
            predictor,
            road.clone(),
            &self.follower_params,
        )
    }

    /// The follower controller of `[follower] controller`.
    pub fn follower_controller(&self) -> Result<Box<dyn FollowerController>, ScenarioError> {
        Ok(match self.raw.follower.controller {
            FollowerKind::Acc => Box::new(GapAcc::new(
                self.raw.follower.desired_gap_m,
                self.speeds.v_cc,
            )),
            FollowerKind::Mpc => {
                let road = Arc::new(self.road.clone());
                let predictor = self.predictor(&road)?;
                Box::new(self.mpc_follower(predictor, &road))
            }
        })
    }
}
