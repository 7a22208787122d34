//! Until a learning predictor is trained, the [truck prior](super::TruckPrior) answers in place
//! of the constant speed the predictor would fall back to. The wrapped predictor observes and
//! trains as before, and `is_trained` stays its own (the time a model is trusted is reported).

use super::{Estimates, Horizon, Observation, Predictor, Trajectory};

/// What a follower's predictor answers before it is trained.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UntrainedFallback {
    /// Constant speed (the thesis' baseline).
    Constant,
    /// The [`TruckPrior`]: a truck made like the follower, under CC with downhill speed control
    /// or under our LACC (for `auto` and `ensemble` also a candidate of their mix, see
    /// [`super::make_with_prior`]).
    /// The default: SUMO hilly20, 10 seeds, the prior alone (before `auto` became the ensemble;
    /// README.md has today's figures) moved the predictor followers' saving against constant
    /// speed from 1.10 to 2.95 % and the followers over 1.3x their leader's brake energy from 38
    /// to 14 of 49.
    #[default]
    TruckPrior,
}

impl std::str::FromStr for UntrainedFallback {
    type Err = String;

    /// The names of scenario files (`truck_prior`, `constant`), for parameters passed as text
    /// (the FMU's `until_trained`, the Python follower's).
    fn from_str(name: &str) -> Result<Self, String> {
        match name {
            "truck_prior" => Ok(UntrainedFallback::TruckPrior),
            "constant" => Ok(UntrainedFallback::Constant),
            other => Err(format!(
                "until_trained = {other:?} refused: use truck_prior or constant"
            )),
        }
    }
}

pub struct PriorFallback {
    inner: Box<dyn Predictor>,
    prior: Box<dyn Predictor>,
}

impl PriorFallback {
    pub fn new(inner: Box<dyn Predictor>, prior: Box<dyn Predictor>) -> Self {
        PriorFallback { inner, prior }
    }
}

impl Predictor for PriorFallback {
    pass_through_to_inner!();

    fn observe(&mut self, obs: &Observation) {
        self.inner.observe(obs);
        self.prior.observe(obs);
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        if self.inner.is_trained() {
            self.inner.predict(horizon)
        } else {
            self.prior.predict(horizon)
        }
    }

    fn is_trained(&self) -> bool {
        self.inner.is_trained()
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.prior.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::UntrainedFallback;

    #[test]
    fn the_fallback_is_named_as_in_scenario_files_and_a_bad_name_is_refused() {
        assert_eq!("truck_prior".parse(), Ok(UntrainedFallback::TruckPrior));
        assert_eq!("constant".parse(), Ok(UntrainedFallback::Constant));
        let e = "sometimes".parse::<UntrainedFallback>().unwrap_err();
        assert!(
            e.contains("until_trained") && e.contains("sometimes"),
            "{e}"
        );
    }
}
