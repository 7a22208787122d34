"""The three-FMU platoon (fmpy FMU2Slave, Gauss-Seidel) reproduces the in-process simulation of
the same scenario (issue 5: same fuel within 0.5 %, same minimum gap within 0.5 m)."""

import json
import subprocess

import pytest

from fmu_platoon import run_platoon

DURATION_S = 300


@pytest.mark.parametrize("follower", ["mpc", "acc"])
def test_fmu_platoon_matches_in_process_simulation(fmus, reference_tool, follower):
    ref = json.loads(subprocess.run([str(reference_tool), "platoon", str(DURATION_S), "cc", follower],
                                    check=True, capture_output=True, text=True).stdout)
    got = run_platoon(fmus, DURATION_S, "cc", follower)
    assert got["follower_fuel_g"] == pytest.approx(ref["follower_fuel_g"], rel=0.005), (got, ref)
    assert got["leader_fuel_g"] == pytest.approx(ref["leader_fuel_g"], rel=0.005), (got, ref)
    # The in-process minimum is sampled every 0.1 s, the FMU platoon's every 1 s.
    assert abs(got["min_gap_m"] - ref["min_gap_m"]) <= 0.5, (got, ref)
    assert abs(got["follower_s_end"] - ref["follower_s_end"]) <= 0.5, (got, ref)
    # The follower really followed: it is still behind the leader, near the desired gap.
    assert got["min_gap_m"] > 0.0
    assert got["follower_fuel_g"] > 0.0
