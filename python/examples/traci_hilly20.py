"""SUMO's trucks on hilly20 driven by leadpredict through libsumo, as `leadpredict-sumo` drives them.

The way SUMO users script a simulation: SUMO (libsumo, in-process TraCI) moves every vehicle,
and this script drives the truck types that the plugin's scenario file lists under [types]:
the platoon leaders (`truck_lead_cc`, `truck_lead_lacc`) with our CC / LACC truck controllers,
the followers (`truck_follower`) with the predictor + MPC. Every SUMO step (0.1 s) each such
truck reads from SUMO its speed, its place on the route, the vehicle ahead in radar range
(`getLeader`) and the one behind (`getFollower`, for the air-drag saving of drafting), and
gets from its `leadpredict.SumoTruck` the speed our truck model reaches under the controller's
engine torque and brake force, which it asks SUMO for (`setSpeed`). Cars and the other trucks
are SUMO's own.

`leadpredict.SumoScenario` reads the same TOML as `leadpredict-sumo run`, so the trucks have
the same models, controllers, sensor noise and slope map (from the network's 3D lane shapes),
and the follower fuel equals the plugin's (tests/python/test_traci_example.py):

    export SUMO_HOME=$(.venv/bin/python -c 'import sumo,sys;sys.stdout.write(sumo.SUMO_HOME)')
    .venv/bin/python python/examples/traci_hilly20.py --end 300 --out out/traci_hilly20.json
    cargo run --release -p leadpredict-sumo -- run scenarios/sumo/hilly20_mpc_predictor.toml \
        --end 300 --out out/sumo_hilly20      # the same run in Rust

Prints and writes per controlled truck: fuel from our VECTO map [g], distance, min and mean gap;
the followers' total fuel and the number of SUMO collisions.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import libsumo as traci
import sumolib

import leadpredict as lp

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "sumo" / "hilly20_mpc_predictor.toml"
# How far behind a truck the vehicle whose wake counts is looked for [m] (the plugin's).
FOLLOWER_RANGE_M = 100.0


def route_of(scenario, net, vehicle):
    """The vehicle's route for leadpredict: each edge's rightmost lane with its 3D shape (from
    the network file: TraCI gives lane shapes in 2D) and SUMO's driving distance to each edge."""
    edges = list(traci.vehicle.getRoute(vehicle))
    lanes, offsets, start = [], [], 0.0
    for i, edge in enumerate(edges):
        lane = f"{edge}_0"
        lanes.append((traci.lane.getLength(lane), net.getLane(lane).getShape3D()))
        offsets.append(start)
        if i + 1 < len(edges):
            start += traci.simulation.getDistanceRoad(edge, 0.0, edges[i + 1], 0.0, True)
    return scenario.route(vehicle, edges, lanes, offsets)


def ahead(vehicle, range_m):
    """The vehicle ahead within radar range: (id, bumper-to-bumper gap [m], speed, length), or None.
    getLeader's distance leaves out our minGap, and may reach beyond the range asked for."""
    found = traci.vehicle.getLeader(vehicle, range_m)
    if not found or not found[0]:
        return None
    leader, distance = found
    gap = distance + traci.vehicle.getMinGap(vehicle)
    if gap > range_m:
        return None
    return leader, gap, traci.vehicle.getSpeed(leader), traci.vehicle.getLength(leader)


def gap_behind(vehicle):
    """Bumper-to-bumper gap to the vehicle behind within FOLLOWER_RANGE_M [m], or None."""
    found = traci.vehicle.getFollower(vehicle, FOLLOWER_RANGE_M)
    if not found or not found[0]:
        return None
    gap = found[1] + traci.vehicle.getMinGap(found[0])
    return gap if 0.0 <= gap <= FOLLOWER_RANGE_M else None


def result(truck, gaps):
    return {
        "controller": truck.controller,
        "fuel_model_g": truck.fuel_g,
        "distance_m": truck.distance_m,
        "min_gap_m": min(gaps) if gaps else math.nan,
        "mean_gap_m": sum(gaps) / len(gaps) if gaps else math.nan,
        "safety_interventions": truck.safety_interventions,
    }


def run(scenario_file=SCENARIO, end_s=None, seed=None):
    """Runs the scenario until `end_s` (default: the file's); returns each controlled truck's
    results, the MPC followers' total fuel and the collision count."""
    scenario = lp.SumoScenario.from_toml(scenario_file, seed=seed, end_s=end_s)
    end = scenario.end_s if scenario.end_s is not None else math.inf
    traci.start(["sumo", *scenario.sumo_args()])
    net = sumolib.net.readNet(traci.simulation.getOption("net-file"))
    dt = traci.simulation.getDeltaT()
    routes, trucks, gaps, done, collisions = {}, {}, {}, {}, 0
    try:
        t = traci.simulation.getTime()
        while traci.simulation.getMinExpectedNumber() > 0 and t < end:
            for truck in trucks.values():
                truck.solve_pending()
            traci.simulationStep()
            t = traci.simulation.getTime()
            for veh in traci.simulation.getArrivedIDList():
                if veh in trucks:
                    done[veh] = result(trucks.pop(veh), gaps.pop(veh))
            # Counted as the plugin does: steps with a collision.
            collisions += bool(traci.simulation.getCollidingVehiclesIDList())
            for veh in traci.simulation.getDepartedIDList():
                vtype = traci.vehicle.getTypeID(veh)
                if scenario.controller(vtype) is None:
                    continue  # SUMO drives it
                key = traci.vehicle.getRouteID(veh)
                if key not in routes:
                    routes[key] = route_of(scenario, net, veh)
                trucks[veh] = scenario.truck(
                    veh, vtype, routes[key], t, traci.vehicle.getRouteIndex(veh),
                    traci.vehicle.getRoadID(veh), traci.vehicle.getLanePosition(veh),
                    traci.vehicle.getSpeed(veh))
                gaps[veh] = []
            # In id order, as the plugin: MPC followers take turns at the QP solve phases.
            for veh in sorted(trucks):
                leader = ahead(veh, scenario.radar_range_m)
                speed = trucks[veh].step(
                    t, dt, traci.vehicle.getSpeed(veh), traci.vehicle.getRouteIndex(veh),
                    traci.vehicle.getRoadID(veh), traci.vehicle.getLanePosition(veh), leader,
                    gap_behind(veh) if scenario.drafting else None)
                traci.vehicle.setSpeed(veh, speed)
                if leader is not None:
                    gaps[veh].append(leader[1])
    finally:
        traci.close()
    done.update({veh: result(truck, gaps[veh]) for veh, truck in trucks.items()})
    followers = [r["fuel_model_g"] for r in done.values() if r["controller"] == "mpc"]
    return {"scenario": str(scenario_file), "end_s": t, "collisions": collisions,
            "followers_fuel_model_g": sum(followers), "trucks": dict(sorted(done.items()))}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", type=Path, default=SCENARIO, help="leadpredict-sumo TOML")
    p.add_argument("--end", type=float, help="simulated time [s] (default: the file's)")
    p.add_argument("--seed", type=int, help="SUMO's traffic seed and the sensor seed")
    p.add_argument("--out", type=Path, help="write the results as JSON")
    a = p.parse_args(argv)
    r = run(a.scenario, a.end, a.seed)
    for veh, tr in r["trucks"].items():
        print(f"{veh:6} {tr['controller']:4} {tr['fuel_model_g']:7.0f} g over "
              f"{tr['distance_m']:6.0f} m, gap min {tr['min_gap_m']:.1f} m mean {tr['mean_gap_m']:.1f} m")
    print(f"MPC followers: {r['followers_fuel_model_g']:.1f} g; {r['collisions']} collisions")
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
