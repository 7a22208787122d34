//! The physics prior the learned map's ridge shrinks towards: what any heavy truck does, whatever
//! its controller, so that a map fitted on a few minutes of road predicts like a truck and not
//! like constant speed where the data have not spoken yet.

use super::{Vector, F_CLIMB_ABOVE_3, F_CLIMB_ABOVE_SET, F_DESCENT_BELOW_1_5, F_DV};

/// Gravity's pull per percent of grade [m/s^2 per %].
const G_PER_PCT: f64 = 9.81 / 100.0;
/// The pull back to the set speed per m/s of speed error [1/s]: a cruise control's time constant
/// of about 10 s (chosen on the tuning logs over 20 s, which let free runs drift below the set
/// speed for minutes after a climb).
const PULL_PER_S: f64 = 0.1;

/// Prior coefficients, in the units of the features (grades in percent): the pull to the set
/// speed; on climbs steeper than 3 % (beyond what a loaded truck holds) gravity's full g per unit
/// grade; on descents steeper than 1.5 % (past rolling and air resistance and engine drag) the
/// coast, g per unit grade, until the cap (the free run's speed clamp); on a climb met above the
/// set speed gravity's full g per unit grade again, since no speed keeper pushes there (a leader
/// arriving at a climb with its downhill overspeed sheds it in seconds). Everything else 0.
pub(super) fn physics_prior() -> Vector {
    let mut theta0 = Vector::zeros();
    theta0[F_DV] = -PULL_PER_S;
    theta0[F_CLIMB_ABOVE_3] = -G_PER_PCT;
    theta0[F_DESCENT_BELOW_1_5] = -G_PER_PCT;
    theta0[F_CLIMB_ABOVE_SET] = -G_PER_PCT;
    theta0
}
