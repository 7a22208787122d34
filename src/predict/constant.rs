//! The constant-speed assumption: the leader keeps its current speed (the thesis' baseline).

use super::{Horizon, Observation, Predictor, Trajectory};

#[derive(Debug, Clone, Default)]
pub struct ConstantSpeed {
    last: Option<Observation>,
}

impl ConstantSpeed {
    pub fn new() -> Self {
        Self::default()
    }

    /// Constant-speed trajectory from an observation (the fallback of every predictor).
    pub fn from_observation(obs: &Observation, horizon: &Horizon) -> Trajectory {
        let v = obs.v.max(0.0);
        Trajectory::from_speeds(obs.t, obs.s, horizon.dt, vec![v; horizon.points()])
    }
}

impl Predictor for ConstantSpeed {
    fn name(&self) -> &'static str {
        "constant"
    }

    fn observe(&mut self, obs: &Observation) {
        self.last = Some(*obs);
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        match &self.last {
            Some(o) => Self::from_observation(o, horizon),
            None => Trajectory::default(),
        }
    }

    fn is_trained(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        self.last = None;
    }
}
