"""The platoon in DNV libcosim (libcosimpy): the FMUs load, connect and run there too.

libcosim has no arithmetic between variables, so the radar (gap and relative speed) is computed
here from the observed outputs and written with an override manipulator before each step; the
controller's commands are connected to the follower plant directly (libcosim's fixed-step
algorithm is Jacobi-like: the plant gets the command with one step of delay). The step is 0.1 s,
the Truck FMU's own integration step: the controller holds its command for 1 s (its control
period), so the plant drives the reference's commands for nine tenths of every period. At 1 s
steps the plant drove each period on the previous command and the follower ended 4 m off the
reference whenever the gap was moving (200 s into this hilly start it still closes at 0.3 m/s)."""

import json
import subprocess

import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from fmu_platoon import GAP0, LEADER_S0, V0


def vrs(execution, index):
    return {v.name.decode(): v.reference for v in execution.slave_variables(index)}


DURATION_S = 200
# libcosim counts time in nanoseconds.
NS = 1_000_000_000
STEPS_PER_S = 10


def test_platoon_runs_in_libcosim(fmus, reference_tool):
    ex = CosimExecution.from_step_size(step_size=NS // STEPS_PER_S)
    leader = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus["Truck"]), instance_name="leader"))
    ctl = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus["LeadFollower"]), instance_name="controller"))
    plant = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus["Truck"]), instance_name="follower"))
    tv, cv = vrs(ex, leader), vrs(ex, ctl)
    assert ex.string_initial_value(leader, tv["controller"], "cc")
    assert ex.real_initial_value(leader, tv["s0"], LEADER_S0)
    assert ex.real_initial_value(plant, tv["s0"], LEADER_S0 - GAP0)
    for name in ("engine_torque_cmd", "brake_force_cmd"):
        # This call returns libcosim's raw C status (0: success).
        assert ex.connect_real_variables(ctl, cv[name], plant, tv[name]) == 0
    observer = CosimObserver.create_last_value()
    assert ex.add_observer(observer)
    radar = CosimManipulator.create_override()
    assert ex.add_manipulator(radar)

    inputs = [cv["v_own"], cv["s_own"], cv["radar_gap"], cv["radar_relative_speed"]]
    radar.slave_real_values(ctl, inputs, [V0, LEADER_S0 - GAP0, GAP0, 0.0])
    gaps = []
    for _ in range(DURATION_S * STEPS_PER_S):
        assert ex.step()
        ls, lv = observer.last_real_values(leader, [tv["s"], tv["v"]])
        fs, fv = observer.last_real_values(plant, [tv["s"], tv["v"]])
        gaps.append(ls - fs)
        radar.slave_real_values(ctl, inputs, [fv, fs, max(ls - fs, 0.0), lv - fv])
    status = ex.status()
    assert status.current_time == DURATION_S * NS
    assert min(gaps) > 5.0, min(gaps)
    fuel = observer.last_real_values(plant, [tv["fuel_used"]])[0]
    # The leader drives itself, so libcosim's coupling cannot change it: it must burn what the
    # in-process simulation of the same truck burns (issue 5's 0.5 %).
    ref = json.loads(subprocess.run([str(reference_tool), "platoon", str(DURATION_S), "cc", "mpc"],
                                    check=True, capture_output=True, text=True).stdout)
    leader_fuel = observer.last_real_values(leader, [tv["fuel_used"]])[0]
    assert leader_fuel == pytest.approx(ref["leader_fuel_g"], rel=0.005), (leader_fuel, ref)
    # The follower: libcosim hands the plant each new command one step (0.1 s) late. It keeps
    # the safe gap (12 m) and ends where the Gauss-Seidel reference ends: 0.1 s at the 2.5 m/s
    # it closes at most on this start moves it by 0.25 m per command change, which the gap
    # control then corrects. A tenth of each second on the previous command changes the fuel by
    # a tenth of the command's change at most: 5 % on these hills (at 1 s steps it was 10 %).
    assert min(gaps) > 12.0, min(gaps)
    assert abs(fs - ref["follower_s_end"]) < 0.5, (fs, ref)
    assert fuel == pytest.approx(ref["follower_fuel_g"], rel=0.05), (fuel, ref)
