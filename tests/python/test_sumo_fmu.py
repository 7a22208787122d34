"""The LeadFollower FMU as a drop-in controller in SUMO: SUMO (libsumo from the eclipse-sumo wheel)
and the FMUs (fmpy FMU2Slave) stepped together, as the Rust plugin (sumo_plugin/) does with its
in-process controllers.

One SUMO step of 0.1 s:
1. SUMO gives the follower's radar: the vehicle ahead (getLeader, bumper to bumper) and its speed;
2. LeadFollower.fmu (predictor + MPC) turns radar and own state into engine torque and brake force;
3. Truck.fmu (controller = inputs) integrates the follower truck under that command, and a second
   Truck.fmu (controller = cc) the platoon leader;
4. both speeds are pushed to SUMO with setSpeed, which moves the vehicles and checks collisions.

The network is hilly20 (scenarios/sumo): x along the road is the position in the VECTO long-haul
profile that the FMUs carry as their default road, so the FMU's slope map matches SUMO's.

Run from the repo root: .venv/bin/python -m pytest tests/python/test_sumo_fmu.py
Needs target/fmu/*.fmu from `cargo run -p xtask -- fmu` (skipped with a message otherwise).
"""

import json
import shutil
from pathlib import Path

import pytest

from conftest import target_dir

libsumo = pytest.importorskip("libsumo", reason="libsumo (eclipse-sumo wheel) is not installed")
fmpy = pytest.importorskip("fmpy", reason="fmpy is not installed")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios" / "sumo"
STEP_S = 0.1
DURATION_S = 900.0
TRUCK_LENGTH_M = 16.5
MIN_GAP_SUMO_M = 2.5  # vType minGap: getLeader's distance excludes it
DESIRED_GAP_M = 24.0
SAFE_GAP_M = 12.0
V0 = 80.0 / 3.6
RADAR_RANGE_M = 250.0
LEADER_X0 = 200.0

ROUTES = f"""<routes>
    <vType id="fmu_truck" vClass="truck" length="{TRUCK_LENGTH_M}" minGap="{MIN_GAP_SUMO_M}" maxSpeed="27.8"
           accel="2" decel="6" emergencyDecel="9" tau="0.5" lcSpeedGain="0" lcKeepRight="10"/>
    <vType id="car" vClass="passenger" maxSpeed="36.1" speedFactor="normc(1,0.1,0.75,1.2)"/>
    <route id="highway" edges="hw0 hw1 hw2 hw3"/>
    <vehicle id="leader" type="fmu_truck" route="highway" depart="0" departLane="0"
             departPos="{LEADER_X0}" departSpeed="{V0:.3f}"/>
    <vehicle id="ego" type="fmu_truck" route="highway" depart="0" departLane="0"
             departPos="{LEADER_X0 - TRUCK_LENGTH_M - DESIRED_GAP_M}" departSpeed="{V0:.3f}"/>
    <!-- Cars overtake on the left lane (lane changes of the two trucks are disabled below). -->
    <flow id="cars" type="car" route="highway" begin="0" end="{DURATION_S}" vehsPerHour="400"
          departLane="1" departSpeed="desired"/>
</routes>
"""


def find_fmus():
    """Truck.fmu and LeadFollower.fmu from $CARGO_TARGET_DIR/fmu or target/fmu."""
    for d in (target_dir() / "fmu", REPO / "target" / "fmu"):
        paths = {m: d / f"{m}.fmu" for m in ("Truck", "LeadFollower")}
        if all(p.is_file() for p in paths.values()):
            return paths
    pytest.skip("LeadFollower.fmu / Truck.fmu not built: run `cargo run -p xtask -- fmu` first")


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


def run_cosimulation(fmus, workdir):
    (workdir / "fmu.rou.xml").write_text(ROUTES)
    collisions = workdir / "collisions.xml"
    libsumo.start([
        "sumo", "-n", str(SCENARIOS / "hilly20.net.xml"), "-r", str(workdir / "fmu.rou.xml"),
        "--step-length", str(STEP_S), "--step-method.ballistic", "true",
        "--collision.action", "warn", "--collision-output", str(collisions),
        "--no-step-log", "true", "--seed", "7",
    ])
    leader = Slave(fmus["Truck"], "leader")
    plant = Slave(fmus["Truck"], "ego_plant")
    ctl = Slave(fmus["LeadFollower"], "ego_controller")
    ego_x0 = LEADER_X0 - TRUCK_LENGTH_M - DESIRED_GAP_M
    leader.set(controller="cc", s0=LEADER_X0, v0=V0, max_step=STEP_S)
    plant.set(controller="inputs", s0=ego_x0, v0=V0, max_step=STEP_S)
    ctl.set(follower="mpc", predictor="auto", desired_gap=DESIRED_GAP_M, safe_gap=SAFE_GAP_M,
            leader_length=TRUCK_LENGTH_M, max_step=STEP_S, v_own=V0, s_own=ego_x0,
            radar_gap=DESIRED_GAP_M, radar_relative_speed=0.0, radar_target=True)
    for s in (leader, plant, ctl):
        s.initialize()
    log = {"t": [], "gap": [], "fallback": [], "sumo_vs_plant": [], "ego_x_vs_plant": [],
           "collisions": 0, "mpc_status": []}
    t = 0.0
    try:
        libsumo.simulationStep()  # insert both trucks
        for veh in ("leader", "ego"):
            libsumo.vehicle.setLaneChangeMode(veh, 0)
        while t < DURATION_S - 1e-9:
            log["collisions"] += len(libsumo.simulation.getCollidingVehiclesIDList())
            ego_v = libsumo.vehicle.getSpeed("ego")
            ego_x = libsumo.vehicle.getPosition("ego")[0]
            fs, fv = plant.real("s", "v")
            log["sumo_vs_plant"].append(abs(ego_v - fv))
            log["ego_x_vs_plant"].append(abs(ego_x - fs))
            ahead = libsumo.vehicle.getLeader("ego", RADAR_RANGE_M)
            target = bool(ahead) and ahead[0] != ""
            gap = ahead[1] + MIN_GAP_SUMO_M if target else 0.0
            rel = libsumo.vehicle.getSpeed(ahead[0]) - ego_v if target else 0.0
            # The FMU controller sees what SUMO sees; the plant is the truck SUMO moves.
            ctl.set(v_own=fv, s_own=fs, radar_gap=gap, radar_relative_speed=rel, radar_target=target)
            ctl.fmu.doStep(t, STEP_S)
            torque, brake = ctl.real("engine_torque_cmd", "brake_force_cmd")
            plant.set(engine_torque_cmd=torque, brake_force_cmd=brake)
            plant.fmu.doStep(t, STEP_S)
            leader.fmu.doStep(t, STEP_S)
            log["t"].append(t)
            log["gap"].append(gap if target else float("nan"))
            log["fallback"].append(ctl.integer("fallback"))
            log["mpc_status"].append(ctl.integer("mpc_status"))
            libsumo.vehicle.setSpeed("leader", leader.real("v")[0])
            libsumo.vehicle.setSpeed("ego", plant.real("v")[0])
            libsumo.simulationStep()
            t += STEP_S
        log["leader_fuel_g"] = leader.real("fuel_used")[0]
        log["ego_fuel_g"] = plant.real("fuel_used")[0]
        log["ego_distance_m"] = plant.real("s")[0] - ego_x0
        log["leader_distance_m"] = leader.real("s")[0] - LEADER_X0
    finally:
        libsumo.close()
        for s in (leader, plant, ctl):
            s.close()
    log["collision_xml"] = collisions.read_text()
    return log


@pytest.fixture(scope="module")
def cosim(tmp_path_factory):
    fmus = find_fmus()
    log = run_cosimulation(fmus, tmp_path_factory.mktemp("sumo_fmu"))
    summary = {k: v for k, v in log.items() if not isinstance(v, list)}
    summary["min_gap_m"] = min(g for g in log["gap"] if g == g)
    summary["fallback_share"] = sum(1 for f in log["fallback"] if f) / len(log["fallback"])
    print(json.dumps({k: v for k, v in summary.items() if k != "collision_xml"}, indent=1))
    return log


def test_no_collision_in_sumo(cosim):
    assert cosim["collisions"] == 0
    assert "<collision " not in cosim["collision_xml"]


def test_sumo_drives_the_fmu_plant(cosim):
    # SUMO moved the follower at the speed the FMU plant asked for (its safe-speed check never had
    # to intervene) and at the plant's position: one step of ballistic update at most apart
    # (0.1 s x 1 m/s^2 x 0.1 s is far below 1 cm), plus the shape's 1 mm height rounding.
    assert max(cosim["sumo_vs_plant"]) < 1e-3
    assert max(cosim["ego_x_vs_plant"]) < 0.05


def test_fmu_follows_safely_and_closely(cosim):
    gaps = [g for g in cosim["gap"] if g == g]
    # The radar always had the leader: the follower never dropped behind the 250 m range.
    assert len(gaps) == len(cosim["gap"])
    # The MPC keeps the gap above its safe distance (12 m); the emergency law takes over there and
    # removes a closing speed dv within about dv / (2 k_speed) = 1 m for dv <= 2 m/s (k_speed 1/s).
    assert min(gaps) > SAFE_GAP_M - 1.0, min(gaps)
    # ... and follows: the mean gap stays near the 24 m desired gap, not hundreds of metres.
    mean_gap = sum(gaps) / len(gaps)
    assert 0.5 * DESIRED_GAP_M < mean_gap < 2.0 * DESIRED_GAP_M, mean_gap
    # The follower covered the leader's distance to within the change in gap.
    assert abs(cosim["ego_distance_m"] - cosim["leader_distance_m"]) < 2.0 * DESIRED_GAP_M
    # The QP plan, not the safety law, drove nearly all the time, and the QP solved.
    fallback_share = sum(1 for f in cosim["fallback"] if f) / len(cosim["fallback"])
    assert fallback_share < 0.1, fallback_share
    assert cosim["mpc_status"][-1] in (0, 1)
