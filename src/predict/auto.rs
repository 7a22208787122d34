//! `classifier` (until issue 11 also `auto`, now the [ensemble](super::EnsemblePredictor), which
//! generalizes better to leaders we did not build): the controller classifier the thesis leaves to future work (section 7.2). It runs the
//! CC predictor ([`SwitchedArx`]) and the LACC predictor ([`SwitchedGreybox`]) side by side and
//! answers with the one whose controller it believes drives the leader (with the other while
//! that one is untrained and the other trained).
//!
//! Evidence, in order of weight:
//! 1. The pattern that tells the controllers apart (section 2.4): an LACC coasts into a speed dip
//!    *before* a downhill, a CC only rises above v_CC on it. The grey-box predictor records every
//!    downhill profile with its dip and learns the start rule that explains the dips best; "no
//!    look-ahead" winning means CC.
//! 2. Until a downhill has been seen, the recent prediction error of both predictors over the
//!    last minute of checked predictions (the thesis' suggestion); CC is the prior.

use std::collections::VecDeque;

use super::switched_greybox::self_check::DuePoints;
use super::switched_greybox::StartRule;
use super::{
    Estimates, Horizon, Observation, Predictor, RoadMap, SwitchedArx, SwitchedGreybox, Trajectory,
};
use crate::control::ControllerKind;

/// Lead time of the checked predictions [s] and how often one is made [s].
const CHECK_AHEAD_S: f64 = 30.0;
const CHECK_EVERY_S: f64 = 10.0;
/// Checked predictions remembered per predictor (five minutes of checks).
const CHECKS_KEPT: usize = 30;
/// Checked predictions needed before their errors may decide (one minute of checks).
const CHECKS_TO_DECIDE: usize = 6;
/// The LACC predictor wins on errors only when its squared errors are below this fraction of
/// the CC predictor's: CC is the prior, and the two agree on most of a road.
const LACC_ERROR_RATIO: f64 = 0.8;

pub struct AutoPredictor {
    cc: Box<dyn Predictor>,
    lacc: SwitchedGreybox,
    /// Which of the CC and LACC predictors was checked more accurate.
    checks: ControllerChecks,
    belief: Option<ControllerKind>,
    name: &'static str,
}

impl AutoPredictor {
    pub fn new(road: RoadMap) -> Self {
        Self::named("classifier", road)
    }

    /// The classifier under another name.
    pub fn named(name: &'static str, road: RoadMap) -> Self {
        AutoPredictor {
            name,
            ..Self::with_predictors(
                Box::new(SwitchedArx::new(road.clone())),
                SwitchedGreybox::new(road),
            )
        }
    }

    pub fn with_predictors(cc: Box<dyn Predictor>, lacc: SwitchedGreybox) -> Self {
        AutoPredictor {
            cc,
            lacc,
            checks: ControllerChecks::default(),
            belief: None,
            name: "classifier",
        }
    }

    /// The controller currently believed to drive the leader.
    pub fn controller(&self) -> ControllerKind {
        self.belief.unwrap_or(ControllerKind::Cc)
    }

    /// The predictor that answers: the believed controller's, unless it is untrained while the
    /// other is trained. A belief can flip to CC late in a trip (a downhill without a dip makes
    /// "no look-ahead" the grey box's best start rule) before the switched ARX has trained; its
    /// constant-speed fallback then replaced a trusted grey box, which with that rule models a
    /// CC leader itself (hilly20 seed 3, p2_1, 950-1070 s).
    fn answering(&self) -> ControllerKind {
        let believed = self.controller();
        let trained = |k| match k {
            ControllerKind::Cc => self.cc.is_trained(),
            ControllerKind::Lacc => self.lacc.is_trained(),
        };
        let other = match believed {
            ControllerKind::Cc => ControllerKind::Lacc,
            ControllerKind::Lacc => ControllerKind::Cc,
        };
        if !trained(believed) && trained(other) {
            other
        } else {
            believed
        }
    }

    fn classify(&self) -> Option<ControllerKind> {
        classify(&self.lacc, &self.checks.errors)
    }
}

/// Checked predictions of the CC and LACC predictors: every `CHECK_EVERY_S` both predict
/// `CHECK_AHEAD_S` ahead while no downhill has decided the question, and their squared errors
/// against what was observed then are kept.
#[derive(Default)]
pub(super) struct ControllerChecks {
    /// Pending checks: speeds predicted by CC and by LACC, at their time.
    pending: DuePoints<(f64, f64)>,
    /// Squared errors of the checked predictions (CC, LACC).
    pub(super) errors: VecDeque<(f64, f64)>,
    next_check_t: Option<f64>,
}

impl ControllerChecks {
    pub(super) fn observe(
        &mut self,
        obs: &Observation,
        cc: &dyn Predictor,
        lacc: &SwitchedGreybox,
    ) {
        let errors = &mut self.errors;
        self.pending.mature(obs.t, |(v_cc, v_lacc)| {
            if errors.len() >= CHECKS_KEPT {
                errors.pop_front();
            }
            errors.push_back(((v_cc - obs.v).powi(2), (v_lacc - obs.v).powi(2)));
        });
        let (a, b) = lacc.lookahead_evidence();
        if a + b == 0
            && self.next_check_t.is_none_or(|t| obs.t >= t)
            && cc.is_trained()
            && lacc.is_trained()
        {
            let h = Horizon {
                length_s: CHECK_AHEAD_S,
                dt: CHECK_AHEAD_S,
            };
            let (pc, pl) = (cc.predict(&h), lacc.predict(&h));
            if let (Some(&vc), Some(&vl)) = (pc.v.last(), pl.v.last()) {
                self.pending.push(obs.t + CHECK_AHEAD_S, (vc, vl));
            }
            self.next_check_t = Some(obs.t + CHECK_EVERY_S);
        }
    }
}

/// The leader's controller from the grey box's look-ahead evidence (its dips before crests) or,
/// without it, from which predictor was checked more accurate (`errors`: CC, LACC squared errors).
pub(super) fn classify(
    lacc: &SwitchedGreybox,
    errors: &VecDeque<(f64, f64)>,
) -> Option<ControllerKind> {
    let (with_dip, without_dip) = lacc.lookahead_evidence();
    if with_dip + without_dip > 0 {
        if let Some(m) = lacc.model() {
            if m.coast.is_some() {
                return Some(if m.rule == StartRule::None {
                    ControllerKind::Cc
                } else {
                    ControllerKind::Lacc
                });
            }
        }
        return Some(if with_dip > without_dip {
            ControllerKind::Lacc
        } else {
            ControllerKind::Cc
        });
    }
    if errors.len() >= CHECKS_TO_DECIDE {
        let (e_cc, e_lacc) = errors
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
        return Some(if e_lacc < LACC_ERROR_RATIO * e_cc {
            ControllerKind::Lacc
        } else {
            ControllerKind::Cc
        });
    }
    None
}

/// The believed controller's predictor's estimates (set speeds), labelled with the belief.
pub(super) fn believed_estimates(
    belief: Option<ControllerKind>,
    cc: &dyn Predictor,
    lacc: &SwitchedGreybox,
) -> Estimates {
    let own = match belief.unwrap_or(ControllerKind::Cc) {
        ControllerKind::Cc => cc.estimates(),
        ControllerKind::Lacc => lacc.estimates(),
    };
    Estimates {
        controller: belief,
        ..own
    }
}

impl Predictor for AutoPredictor {
    fn name(&self) -> &'static str {
        self.name
    }

    fn observe(&mut self, obs: &Observation) {
        self.cc.observe(obs);
        self.lacc.observe(obs);
        self.checks.observe(obs, self.cc.as_ref(), &self.lacc);
        self.belief = self.classify();
    }

    fn predict(&self, horizon: &Horizon) -> Trajectory {
        match self.answering() {
            ControllerKind::Cc => self.cc.predict(horizon),
            ControllerKind::Lacc => self.lacc.predict(horizon),
        }
    }

    fn is_trained(&self) -> bool {
        match self.answering() {
            ControllerKind::Cc => self.cc.is_trained(),
            ControllerKind::Lacc => self.lacc.is_trained(),
        }
    }

    fn estimates(&self) -> Estimates {
        believed_estimates(self.belief, self.cc.as_ref(), &self.lacc)
    }

    fn sample_period_s(&self) -> Option<f64> {
        match (self.cc.sample_period_s(), self.lacc.sample_period_s()) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        }
    }

    fn reset(&mut self) {
        self.cc.reset();
        self.lacc.reset();
        self.checks = ControllerChecks::default();
        self.belief = None;
    }
}
