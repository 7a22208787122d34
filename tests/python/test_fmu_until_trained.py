"""LeadFollower's `until_trained`: what the predictor answers before it has learned the leader,
through fmpy. `truck_prior` (the default, as in scenario files and SUMO) predicts a truck made
like the follower at the follower's set speed; `constant` holds the leader's speed. A bad value
fails the initialization with fmi2Error and a logged message naming the parameter."""

import pytest

from test_fmu_road_table import Instance

V_SET = 80.0 / 3.6
V_LEADER = 20.0
LEVEL = "0,0; 100000,0"


def predicted_60s(fmus, until_trained):
    """The 60 s prediction after 10 s behind a leader 2.2 m/s below the set speed on level road."""
    lf = Instance(fmus["LeadFollower"], until_trained)
    lf.set(road_grade_table=LEVEL, until_trained=until_trained, v_set=V_SET, s_own=0.0,
           v_own=V_LEADER, radar_gap=24.0, radar_relative_speed=0.0)
    lf.initialize()
    t = 0.0
    for _ in range(10):
        lf.set(s_own=V_LEADER * t, v_own=V_LEADER)
        lf.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=1.0)
        t += 1.0
    v60 = lf.real("v_leader_pred_60")
    lf.close()
    return v60


def test_the_truck_prior_returns_a_slow_leader_towards_the_set_speed(fmus):
    prior = predicted_60s(fmus, "truck_prior")
    constant = predicted_60s(fmus, "constant")
    # Constant speed holds the leader's 20 m/s (the radar is noise-free here).
    assert constant == pytest.approx(V_LEADER, abs=0.05)
    # The prior's cruise control returns with a 30 s time constant: after 60 s about 86 % of the
    # 2.2 m/s back; half of it is a margin for the mix's uncertainty band.
    assert prior > V_LEADER + 0.5 * (V_SET - V_LEADER), prior
    assert prior <= V_SET + 0.05, prior


def test_a_bad_until_trained_fails_initialization_and_is_named(fmus):
    inst = Instance(fmus["LeadFollower"], "bad-until")
    inst.set(until_trained="sometimes")
    logged = inst.initialization_error()
    assert "until_trained" in logged and "sometimes" in logged, logged
    inst.close()
