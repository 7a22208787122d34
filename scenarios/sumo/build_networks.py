#!/usr/bin/env python3
"""Builds the SUMO highway networks and routes of scenarios/sumo/ from the bundled road profiles.

Each network is a straight 2-lane highway whose 3D edge shapes follow a VECTO grade profile
(scenarios/roads/): x = distance along the profile, z = elevation (the integral of the grade,
computed exactly as leadpredict::road::Road does), one shape point every SHAPE_STEP_M metres and
one edge (junction) every EDGE_LENGTH_M metres. netconvert from the eclipse-sumo wheel turns the
plain XML into .net.xml; routes (impromptu truck platoons plus car traffic) and a .sumocfg are
written beside it.

`flat10` is a level straight road with two trucks and no other traffic: the SUMO-vs-in-process
drafting check (sumo_plugin/tests/sumo.rs) compares the two there, free of grade sampling.

Usage: .venv/bin/python scenarios/sumo/build_networks.py [--only NAME]   (rewrites the committed files)
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROADS = HERE.parent / "roads"

SHAPE_STEP_M = 50.0
EDGE_LENGTH_M = 5000.0
LANES = 2
# Motorway speed limit; trucks are limited by their vType maxSpeed.
SPEED_LIMIT_MPS = 130 / 3.6
# netconvert writes 2 decimals by default; 1 mm keeps the slope of a 50 m segment within 2e-5.
PRECISION = 3
EMISSION_CLASS_TRUCK = "HBEFA4/TT_AT_gt34-40t_Euro-VI_D-E"


@dataclass
class Profile:
    s: list[float]
    grade: list[float]
    bin_len: float

    def elevation(self, at: float) -> float:
        """Exact integral of the piecewise-constant grade from s[0] to `at` (last grade continues)."""
        z = 0.0
        for i, s0 in enumerate(self.s):
            s1 = self.s[i + 1] if i + 1 < len(self.s) else s0 + self.bin_len
            if at <= s0:
                break
            z += self.grade[i] * (min(at, s1) - s0)
        return z

    def end(self) -> float:
        return self.s[-1] + self.bin_len


def flat_profile(length: float) -> Profile:
    """A level road of `length` metres (one grade bin)."""
    return Profile([0.0], [0.0], length)


def read_profile(path: Path) -> Profile:
    s, grade = [], []
    header = None
    with path.open() as f:
        for line_no, raw in enumerate(f, 1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            fields = [x.strip() for x in next(csv.reader([line]))]
            if header is None:
                header = fields
                if "s_m" not in header or "grade" not in header:
                    sys.exit(f"{path}:{line_no}: header lacks s_m/grade: {line}")
                continue
            try:
                s.append(float(fields[header.index("s_m")]))
                grade.append(float(fields[header.index("grade")]))
            except (ValueError, IndexError) as e:
                sys.exit(f"{path}:{line_no}: {e}")
    return Profile(s, grade, s[-1] - s[-2])


def elevations(profile: Profile, points: list[float]) -> list[float]:
    """Elevation at sorted points in one pass (the per-point integral is O(n) each)."""
    out, z, i = [], 0.0, 0
    cursor = profile.s[0]
    for at in points:
        while i < len(profile.s):
            s1 = profile.s[i + 1] if i + 1 < len(profile.s) else profile.s[i] + profile.bin_len
            if at <= s1:
                break
            z += profile.grade[i] * (s1 - cursor)
            cursor = s1
            i += 1
        g = profile.grade[min(i, len(profile.grade) - 1)]
        out.append(z + g * (at - cursor))
    return out


def hilliest_window(profile: Profile, length: float) -> float:
    """Start of the `length` window with the largest total climb + descent (most grade changes)."""
    step = 500.0
    starts = [profile.s[0] + k * step for k in range(int((profile.end() - length) // step) + 1)]
    best, best_start = -1.0, starts[0]
    for a in starts:
        pts = [a + k * SHAPE_STEP_M for k in range(int(length / SHAPE_STEP_M) + 1)]
        z = elevations(profile, pts)
        total = sum(abs(z[k + 1] - z[k]) for k in range(len(z) - 1))
        if total > best:
            best, best_start = total, a
    return best_start


def sumo_home() -> Path:
    env = os.environ.get("SUMO_HOME")
    if env:
        return Path(env)
    try:
        import sumo  # the eclipse-sumo wheel

        return Path(sumo.SUMO_HOME)
    except ImportError:
        sys.exit("SUMO not found: set SUMO_HOME or run with the project venv (.venv/bin/python)")


def write_plain(name: str, profile: Profile, start: float, length: float, tmp: Path) -> tuple[Path, Path, list[str]]:
    n_edges = max(1, round(length / EDGE_LENGTH_M))
    edge_len = length / n_edges
    pts_per_edge = max(1, round(edge_len / SHAPE_STEP_M))
    nodes, edges, edge_ids = [], [], []
    node_s = [start + k * edge_len for k in range(n_edges + 1)]
    node_z = elevations(profile, node_s)
    for k, (s, z) in enumerate(zip(node_s, node_z)):
        nodes.append(f'  <node id="n{k}" x="{s - start:.3f}" y="0" z="{z:.3f}" type="priority"/>')
    for k in range(n_edges):
        pts = [node_s[k] + j * edge_len / pts_per_edge for j in range(pts_per_edge + 1)]
        zs = elevations(profile, pts)
        shape = " ".join(f"{p - start:.3f},0,{z:.3f}" for p, z in zip(pts, zs))
        eid = f"hw{k}"
        edge_ids.append(eid)
        edges.append(
            f'  <edge id="{eid}" from="n{k}" to="n{k + 1}" priority="10" numLanes="{LANES}" '
            f'speed="{SPEED_LIMIT_MPS:.2f}" shape="{shape}"/>'
        )
    nod = tmp / f"{name}.nod.xml"
    edg = tmp / f"{name}.edg.xml"
    nod.write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    edg.write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    return nod, edg, edge_ids


VTYPES = f"""    <!-- Trucks driven by leadpredict (speed pushed with setSpeed each step). Loose speed/accel/decel limits so that SUMO
         only intervenes through its safe-speed check; no speed-gain lane changes (they keep right). -->
    <vType id="truck_lead_cc" vClass="truck" length="16.5" minGap="2.5" maxSpeed="27.8" accel="2" decel="6"
           emergencyDecel="9" tau="0.5" speedFactor="1" lcSpeedGain="0" lcKeepRight="10"
           emissionClass="{EMISSION_CLASS_TRUCK}" mass="40000" color="0,0,1"/>
    <vType id="truck_lead_lacc" vClass="truck" length="16.5" minGap="2.5" maxSpeed="27.8" accel="2" decel="6"
           emergencyDecel="9" tau="0.5" speedFactor="1" lcSpeedGain="0" lcKeepRight="10"
           emissionClass="{EMISSION_CLASS_TRUCK}" mass="40000" color="0,0.6,1"/>
    <vType id="truck_follower" vClass="truck" length="16.5" minGap="2.5" maxSpeed="27.8" accel="2" decel="6"
           emergencyDecel="9" tau="0.5" speedFactor="1" lcSpeedGain="0" lcKeepRight="10"
           emissionClass="{EMISSION_CLASS_TRUCK}" mass="40000" color="1,0.5,0"/>
    <!-- Ordinary traffic with SUMO's own models. -->
    <vType id="truck_sumo" vClass="truck" length="16.5" maxSpeed="23.6" speedFactor="normc(1,0.03,0.9,1.05)"
           emissionClass="{EMISSION_CLASS_TRUCK}" mass="40000" color="0.5,0.5,0.5"/>
    <vType id="car" vClass="passenger" maxSpeed="36.1" speedFactor="normc(1,0.1,0.75,1.2)" color="1,1,0"/>"""


def platoon(pid: str, depart: float, leader: str, n_followers: int, headway_s: float = 2.2) -> list[str]:
    out = []
    types = [leader] + ["truck_follower"] * n_followers
    for k, vtype in enumerate(types):
        out.append(
            f'    <vehicle id="{pid}_{k}" type="{vtype}" route="highway" depart="{depart + k * headway_s:.1f}" '
            f'departLane="0" departSpeed="22.2"/>'
        )
    return out


def write_routes(path: Path, edge_ids: list[str], platoons: list[tuple], end_s: float, cars_per_hour: int, trucks_per_hour: int, vehicles: list[str] = ()):
    lines = ["<routes>", VTYPES, f'    <route id="highway" edges="{" ".join(edge_ids)}"/>']
    entries = []  # (begin time, xml): SUMO wants vehicles and flows sorted by departure
    for p in platoons:
        for line in platoon(*p):
            entries.append((float(line.split('depart="')[1].split('"')[0]), line))
    for line in vehicles:
        entries.append((float(line.split('depart="')[1].split('"')[0]), line))
    if cars_per_hour > 0:
        entries.append((0.0,
            f'    <flow id="cars" type="car" route="highway" begin="0" end="{end_s:.0f}" vehsPerHour="{cars_per_hour}" '
            f'departLane="random" departSpeed="desired"/>'))
    if trucks_per_hour > 0:
        entries.append((30.0,
            f'    <flow id="trucks" type="truck_sumo" route="highway" begin="30" end="{end_s:.0f}" '
            f'vehsPerHour="{trucks_per_hour}" departLane="0" departSpeed="desired"/>'))
    entries.sort(key=lambda e: e[0])
    lines.extend(line for _, line in entries)
    lines.append("</routes>")
    path.write_text("\n".join(lines) + "\n")


def write_cfg(path: Path, net: str, routes: str, end_s: float):
    path.write_text(
        f"""<configuration>
    <input>
        <net-file value="{net}"/>
        <route-files value="{routes}"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="{end_s:.0f}"/>
        <step-length value="0.1"/>
    </time>
    <processing>
        <!-- Positions integrate the mean speed of a step, as the truck model does. -->
        <step-method.ballistic value="true"/>
        <collision.action value="warn"/>
        <collision.check-junctions value="true"/>
        <time-to-teleport value="-1"/>
    </processing>
    <random_number>
        <seed value="42"/>
    </random_number>
    <report>
        <no-step-log value="true"/>
    </report>
</configuration>
"""
    )


def build(name: str, profile_file: str | None, start: float | None, length: float | None, platoons, end_s, cars_per_hour, trucks_per_hour, vehicles=(), *, meta):
    # No profile file: a level road.
    profile = read_profile(ROADS / profile_file) if profile_file else flat_profile(length)
    if length is None:
        length = profile.end() - profile.s[0]
    if start is None:
        start = hilliest_window(profile, length)
    netconvert = sumo_home() / "bin" / "netconvert"
    # netconvert records its input and output paths in the .net.xml header: run it in the output
    # directory with relative names only, so the committed networks do not carry this machine's
    # paths. The plain files live beside the network for that run only.
    nod, edg, edge_ids = write_plain(name, profile, start, length, HERE)
    net = HERE / f"{name}.net.xml"
    cmd = [
        str(netconvert), "--node-files", nod.name, "--edge-files", edg.name, "-o", net.name,
        "--offset.disable-normalization", "true", "--precision", str(PRECISION),
        "--no-turnarounds", "true",
        # Keep the profile exactly: netconvert would otherwise smooth steep z changes.
        "--geometry.max-grade.fix", "false", "--geometry.max-grade", "100", "--output.street-names", "false", "--xml-validation", "never",
    ]
    try:
        subprocess.run(cmd, check=True, cwd=HERE)
    finally:
        nod.unlink(missing_ok=True)
        edg.unlink(missing_ok=True)
    write_routes(HERE / f"{name}.rou.xml", edge_ids, platoons, end_s, cars_per_hour, trucks_per_hour, vehicles)
    write_cfg(HERE / f"{name}.sumocfg", f"{name}.net.xml", f"{name}.rou.xml", end_s)
    meta[name] = {
        "profile": f"scenarios/roads/{profile_file}" if profile_file else "flat",
        "profile_start_m": start,
        "length_m": length,
        "elevation_at_x0_m": elevations(profile, [start])[0],
        "shape_step_m": SHAPE_STEP_M,
        "edge_length_m": length / max(1, round(length / EDGE_LENGTH_M)),
    }


# flat10: the follower departs with its front bumper at 16.5 m (the whole truck on the road), the
# leader's back bumper DRAFT_GAP_M ahead of it: both at 80 km/h, bumper-to-bumper gap = the MPC's
# desired gap of flat10_drafting.toml.
DRAFT_GAP_M = 24.0
TRUCK_LENGTH_M = 16.5
FLAT10_VEHICLES = [
    f'    <vehicle id="lead" type="truck_lead_cc" route="highway" depart="0.0" departLane="0" '
    f'departPos="{2 * TRUCK_LENGTH_M + DRAFT_GAP_M:.1f}" departSpeed="22.22"/>',
    f'    <vehicle id="follow" type="truck_follower" route="highway" depart="0.0" departLane="0" '
    f'departPos="{TRUCK_LENGTH_M:.1f}" departSpeed="22.22"/>',
]


# name -> build() arguments (profile, start, length, platoons, end_s, cars/h, SUMO trucks/h[, vehicles]).
NETWORKS = {
    # Short hilly test scenario: the hilliest 20 km of the long-haul cycle; 3 platoons (3, 4, 2 trucks).
    "hilly20": (
        "vecto301_long_haul_10m.csv",
        None,
        20_000.0,
        [("p1", 0.0, "truck_lead_cc", 2), ("p2", 45.0, "truck_lead_lacc", 3), ("p3", 90.0, "truck_lead_cc", 1)],
        1200,
        600,
        60,
    ),
    # Full 108 km long-haul cycle: six platoons over the first 10 minutes.
    "longhaul108": (
        "vecto301_long_haul_10m.csv",
        0.0,
        None,
        [
            ("p1", 0.0, "truck_lead_cc", 2),
            ("p2", 60.0, "truck_lead_lacc", 3),
            ("p3", 150.0, "truck_lead_cc", 1),
            ("p4", 260.0, "truck_lead_lacc", 2),
            ("p5", 380.0, "truck_lead_cc", 3),
            ("p6", 500.0, "truck_lead_lacc", 1),
        ],
        5400,
        900,
        90,
    ),
    # Held out (never tuned on): the whole 25.8 km VECTO regional-delivery profile, denser traffic
    # than hilly20; same platoons (3, 4, 2 trucks).
    "regional26": (
        "vecto301_regional_delivery_10m.csv",
        0.0,
        None,
        [("p1", 0.0, "truck_lead_cc", 2), ("p2", 45.0, "truck_lead_lacc", 3), ("p3", 90.0, "truck_lead_cc", 1)],
        1800,
        900,
        90,
    ),
    # Level straight 10 km, one CC leader and one follower, no other traffic.
    "flat10": (None, 0.0, 10_000.0, [], 600, 0, 0, FLAT10_VEHICLES),
}


def main():
    only = None
    if len(sys.argv) == 3 and sys.argv[1] == "--only":
        only = sys.argv[2]
    elif len(sys.argv) != 1:
        sys.exit("usage: build_networks.py [--only NAME]")
    path = HERE / "networks.json"
    meta: dict = json.loads(path.read_text()) if only and path.exists() else {}
    for name, args in NETWORKS.items():
        if only is None or name == only:
            build(name, *args, meta=meta)
    if only is not None and only not in NETWORKS:
        sys.exit(f"unknown network {only}; known: {', '.join(NETWORKS)}")
    path.write_text(json.dumps(meta, indent=2) + "\n")
    print(json.dumps(meta, indent=2))


if __name__ == "__main__":
    main()
