"""The platoon in DNV libcosim (libcosimpy): the FMUs load, connect and run there too.

libcosim has no arithmetic between variables, so the radar (gap and relative speed) is computed
here from the observed outputs and written with an override manipulator before each step; the
controller's commands are connected to the follower plant directly (libcosim's fixed-step
algorithm is Jacobi-like: the plant gets the command with one step of delay)."""

from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from fmu_platoon import GAP0, LEADER_S0, V0


def vrs(execution, index):
    return {v.name.decode(): v.reference for v in execution.slave_variables(index)}


def test_platoon_runs_in_libcosim(fmus):
    ex = CosimExecution.from_step_size(step_size=1.0)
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
    for _ in range(200):
        assert ex.step()
        ls, lv = observer.last_real_values(leader, [tv["s"], tv["v"]])
        fs, fv = observer.last_real_values(plant, [tv["s"], tv["v"]])
        gaps.append(ls - fs)
        radar.slave_real_values(ctl, inputs, [fv, fs, max(ls - fs, 0.0), lv - fv])
    status = ex.status()
    assert abs(status.current_time - 200.0) < 1e-6
    assert min(gaps) > 5.0, min(gaps)
    fuel = observer.last_real_values(plant, [tv["fuel_used"]])[0]
    assert fuel > 0.0
    # After the start transient the follower keeps the desired 24 m within a few metres.
    assert abs(sum(gaps[-50:]) / 50 - GAP0) < 8.0, gaps[-50:]
