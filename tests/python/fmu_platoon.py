"""A leader -> radar -> follower platoon built from the three FMUs: Truck (leader, own cruise
control), LeadFollower (the observer's controller) and Truck (follower plant), stepped with fmpy's
FMU2Slave in Gauss-Seidel order. The radar is the exact gap and relative speed, as in the
in-process reference with noise-free sensors (`fmu-reference platoon`)."""

import shutil

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

LEADER_S0 = 100.0
GAP0 = 24.0
V0 = 80.0 / 3.6
RADAR_RANGE = 250.0


class Slave:
    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)

    def set(self, **values):
        for k, v in values.items():
            if isinstance(v, str):
                self.fmu.setString([self.vr[k]], [v])
            elif isinstance(v, bool):
                self.fmu.setBoolean([self.vr[k]], [v])
            else:
                self.fmu.setReal([self.vr[k]], [float(v)])

    def real(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def integer(self, name):
        return self.fmu.getInteger([self.vr[name]])[0]

    def initialize(self):
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def run_platoon(fmus, duration_s, leader_controller="cc", follower="mpc"):
    leader = Slave(fmus["Truck"], "leader")
    ctl = Slave(fmus["LeadFollower"], "controller")
    plant = Slave(fmus["Truck"], "follower")
    leader.set(controller=leader_controller, s0=LEADER_S0, v0=V0)
    plant.set(controller="inputs", s0=LEADER_S0 - GAP0, v0=V0)
    ctl.set(follower=follower, v_own=V0, s_own=LEADER_S0 - GAP0, radar_gap=GAP0, radar_relative_speed=0.0)
    for s in (leader, ctl, plant):
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
    min_gap = float("inf")
    t = 0.0
    steps = int(round(duration_s))
    for k in range(steps + 1):
        ls, lv = leader.real("s", "v")
        fs, fv = plant.real("s", "v")
        gap = ls - fs
        min_gap = min(min_gap, gap)
        if k == steps:
            break
        ctl.set(v_own=fv, s_own=fs, radar_gap=max(gap, 0.0), radar_relative_speed=lv - fv,
                radar_target=gap <= RADAR_RANGE)
        ctl.fmu.doStep(t, 1.0)
        torque, brake = ctl.real("engine_torque_cmd", "brake_force_cmd")
        plant.set(engine_torque_cmd=torque, brake_force_cmd=brake)
        plant.fmu.doStep(t, 1.0)
        leader.fmu.doStep(t, 1.0)
        t = (k + 1) * 1.0
    result = {
        "leader_fuel_g": leader.real("fuel_used")[0],
        "follower_fuel_g": plant.real("fuel_used")[0],
        "min_gap_m": min_gap,
        "follower_s_end": plant.real("s")[0],
        "follower_v_end": plant.real("v")[0],
    }
    for s in (leader, ctl, plant):
        s.close()
    return result
