"""The LeadFollower FMU as a drop-in controller in SUMO: SUMO (libsumo from the eclipse-sumo wheel)
and the FMUs (fmpy FMU2Slave) stepped together, as the Rust plugin (sumo_plugin/) does with its
in-process controllers.

One SUMO step of 0.1 s:
1. SUMO gives the follower's radar: the vehicle ahead (getLeader, bumper to bumper) and its speed;
2. LeadFollower.fmu (predictor + MPC) turns radar and own state into engine torque and brake force;
3. Truck.fmu (controller = inputs) integrates the follower truck under that command, and a second
   Truck.fmu (controller = cc) the platoon leader;
4. both speeds are pushed to SUMO with setSpeed, which moves the vehicles and checks collisions.

The follower is taken over deliberately: its SUMO safe-speed check is off (speed mode 30), because
the FMU plant cannot be reset to a speed SUMO chose instead (the Rust plugin can and does), and
SUMO's Krauss check (reaction time tau, decel) is more cautious than the MPC's emergency law, so
the two would drift apart. Safety is then the FMU's job, and SUMO's collision detection (a gap
below minGap counts) must stay silent.

The network is hilly20 (scenarios/sumo): x along the road is the position in the VECTO long-haul
profile that the FMUs carry as their default road, so the FMU's slope map matches SUMO's (up to
the few metres by which the 3D lane is longer than its run over 17 km, see shape_stretch).

Run from the repo root: .venv/bin/python -m pytest tests/python/test_sumo_fmu.py
The FMUs come from conftest's `fmus` fixture (`cargo run -p xtask -- fmu` when missing or stale).
"""

import bisect
import csv
import json
import math
from pathlib import Path

import pytest

libsumo = pytest.importorskip("libsumo", reason="libsumo (eclipse-sumo wheel) is not installed")
fmpy = pytest.importorskip("fmpy", reason="fmpy is not installed")

from fmu_platoon import Slave  # noqa: E402  (after the skips: it imports fmpy)

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios" / "sumo"
STEP_S = 0.1
DURATION_S = 900.0
TRUCK_LENGTH_M = 16.5
MIN_GAP_SUMO_M = 2.5  # vType minGap: getLeader's distance excludes it
DESIRED_GAP_M = 24.0
SAFE_GAP_M = 12.0
V0 = 80.0 / 3.6
V_MAX = 25.0  # LeadFollower's v_max (the MPC's speed limit)
# The MPC's emergency gap law below the safe distance (leadpredict::mpc::MpcConfig defaults).
EMERGENCY_K_GAP = 0.2  # 1/s^2
EMERGENCY_K_SPEED = 1.0  # 1/s
# Steepest grade of the hilly20 network (scenarios/sumo/README.md): a leader climbing it
# decelerates at most at g x 6.7 % (its engine only reduces that).
MAX_GRADE = 0.067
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


INTERNAL_LANE_M = 0.1


def shape_stretch():
    """x -> how much longer the hilly20 lane is than its run from 0 to x [m].

    SUMO moves vehicles along the 3D lane (the odometer is the along-road distance, as the plant's s
    is), while x is the run, the profile's distance coordinate: the two part by the integral of
    sqrt(1 + grade^2) - 1 over the network's 50 m shape segments (about 8 m over 17 km of hills),
    plus the junctions between edges, whose internal lanes have SUMO's minimum length of 0.1 m
    and no extent in x."""
    meta = json.loads((SCENARIOS / "networks.json").read_text())["hilly20"]
    step = meta["shape_step_m"]
    elevation = {}
    with open(REPO / meta["profile"]) as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        for r in rows:
            elevation[round(float(r["s_m"]) - meta["profile_start_m"], 3)] = float(r["elevation_m"])
    xs, stretch = [0.0], [0.0]
    x = 0.0
    while x + step in elevation and x + step <= meta["length_m"]:
        rise = elevation[x + step] - elevation[x]
        xs.append(x + step)
        stretch.append(stretch[-1] + math.hypot(step, rise) - step)
        x += step

    def at(x):
        i = min(max(bisect.bisect_right(xs, x) - 1, 0), len(xs) - 2)
        junctions = math.floor(x / meta["edge_length_m"])
        return (stretch[i] + (stretch[i + 1] - stretch[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])
                + INTERNAL_LANE_M * junctions)

    return at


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
    stretch = shape_stretch()
    log = {"t": [], "gap": [], "fallback": [], "sumo_vs_plant": [], "ego_x_vs_plant": [],
           "odometer_vs_plant": [], "collisions": 0, "mpc_status": []}
    t = 0.0
    try:
        libsumo.simulationStep()  # insert both trucks
        for veh in ("leader", "ego"):
            libsumo.vehicle.setLaneChangeMode(veh, 0)
        # All checks but the safe speed: max accel/decel, right of way, red lights (see above).
        libsumo.vehicle.setSpeedMode("ego", 30)
        while t < DURATION_S - 1e-9:
            log["collisions"] += len(libsumo.simulation.getCollidingVehiclesIDList())
            ego_v = libsumo.vehicle.getSpeed("ego")
            ego_x = libsumo.vehicle.getPosition("ego")[0]
            fs, fv = plant.real("s", "v")
            log["sumo_vs_plant"].append(abs(ego_v - fv))
            log["ego_x_vs_plant"].append(abs(ego_x + stretch(ego_x) - fs))
            log["odometer_vs_plant"].append(abs(ego_x0 + libsumo.vehicle.getDistance("ego") - fs))
            ahead = libsumo.vehicle.getLeader("ego", RADAR_RANGE_M)
            # getLeader may return a vehicle beyond the range asked for: the radar does not see it.
            target = bool(ahead) and ahead[0] != "" and ahead[1] + MIN_GAP_SUMO_M <= RADAR_RANGE_M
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
def cosim(fmus, tmp_path_factory):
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
    # SUMO moved the follower at the speed the FMU plant asked for (within the vType's accel and
    # decel limits) over the plant's distance: SUMO's ballistic update and the plant's RK4 under
    # a force held over the step differ by far less than 1 cm per 0.1 s step.
    assert max(cosim["sumo_vs_plant"]) < 1e-3
    assert max(cosim["odometer_vs_plant"]) < 0.05
    # ... and to the plant's place on the road: x (the profile coordinate the FMU's slope map
    # uses) plus the 3D lane's stretch is the plant's s, within the shape's 1 mm height rounding
    # and the 5 cm above. (Without the stretch they part by about 8 m: see shape_stretch.)
    assert max(cosim["ego_x_vs_plant"]) < 0.05


def test_fmu_follows_safely_and_closely(cosim):
    gaps = [g for g in cosim["gap"] if g == g]
    # The radar always had the leader: the follower never dropped behind the 250 m range.
    assert len(gaps) == len(cosim["gap"])
    # Below the safe distance (12 m) the emergency law u = k_gap e + k_speed de/dt drives. Its
    # gap error e'' = -k_speed e' - k_gap e is overdamped (poles p1, p2 = -0.28, -0.72 1/s):
    # entering at closing speed dv, e(t) = -dv (exp(p1 t) - exp(p2 t)) / (p1 - p2) undershoots by
    # about 0.76 dv at its extremum, and a leader decelerating at a holds it a / k_gap lower. dv is
    # at most V_MAX - V0 (the leader's set speed), a at most g x MAX_GRADE on a climb: 6.6 m.
    disc = (EMERGENCY_K_SPEED ** 2 - 4 * EMERGENCY_K_GAP) ** 0.5
    p1, p2 = (-EMERGENCY_K_SPEED + disc) / 2, (-EMERGENCY_K_SPEED - disc) / 2
    ratio = p2 / p1
    undershoot_per_mps = (ratio ** (p1 / (p1 - p2)) - ratio ** (p2 / (p1 - p2))) / (p1 - p2)
    bound = SAFE_GAP_M - undershoot_per_mps * (V_MAX - V0) - 9.81 * MAX_GRADE / EMERGENCY_K_GAP
    assert min(gaps) > bound, (min(gaps), bound)
    # ... and follows: the mean gap stays near the 24 m desired gap, not hundreds of metres.
    mean_gap = sum(gaps) / len(gaps)
    assert 0.5 * DESIRED_GAP_M < mean_gap < 2.0 * DESIRED_GAP_M, mean_gap
    # The follower covered the leader's distance to within the change in gap.
    assert abs(cosim["ego_distance_m"] - cosim["leader_distance_m"]) < 2.0 * DESIRED_GAP_M
    # The QP plan, not the safety law, drove nearly all the time, and the QP solved.
    fallback_share = sum(1 for f in cosim["fallback"] if f) / len(cosim["fallback"])
    assert fallback_share < 0.1, fallback_share
    assert cosim["mpc_status"][-1] in (0, 1)
