"""The Ray study runner against `leadpredict sweep` on the same cells, side by side.

    .venv/bin/python python/benchmarks/sweep_vs_study.py            # the 40-cell benchmark
    .venv/bin/python python/benchmarks/sweep_vs_study.py --gaps 12,24 --masses-t 40 \\
        --drafting true --distance-km 4 --out out/bench_small         # 4 cells, a check

Runs `leadpredict sweep` (rayon on every core) on the grid of the arguments (default: 5 gaps x
40/60 t x drafting on/off x CC/LACC leader = 40 cells on the first 30 km), then
`python -m leadpredict.study` on the same grid as a plan file (`leadpredict.sweep_plan`, the
sweep's own grid function) on a local Ray cluster with one worker per core (`--num-cpus`,
default: all), `--repeats` times alternately (a slow spell of a noisy machine then falls on
both sides); checks that both give the same fuel in every cell, and prints and writes to
OUT/bench.json: every run's wall time, the medians of both (the study's with and without
starting Ray), the overhead ratio of the medians and of each pair, the sweep's and the study
tasks' CPU time per cell (mean: the sweep does not time its cells), the load average before
and after, and the wall time that the per-cell times give on N nodes:

    T(N) = T_start + max(sum(t_cell) / (N k), max(t_cell)) + C t_row

with C cells, k cores (one worker each) per node, t_cell each cell's task wall time measured
here (k tasks at once on this machine, so the contention of k workers per node is in it),
T_start the serial start of Ray (measured here; joining a running cluster is faster) and t_row
the driver's serial work per finished row (measured: the study's wall time not covered by the
tasks). Only an idle machine gives wall times to compare: note the load.
"""

import argparse
import csv
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import leadpredict as lp

ROOT = Path(__file__).resolve().parents[2]
FUEL = ("fuel_constant_kg", "fuel_predictor_kg", "fuel_perfect_kg")


def key(row):
    return (row["leader"], float(row["desired_gap_m"]), float(row["follower_mass_t"]),
            row["drafting"].lower())


def children_cpu_s():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd, **kwargs):
    """Runs `cmd`; returns (wall s, CPU s of it and its children, the completed process)."""
    cpu, wall = children_cpu_s(), time.monotonic()
    done = subprocess.run(cmd, cwd=ROOT, check=True, **kwargs)
    return time.monotonic() - wall, children_cpu_s() - cpu, done


def estimate(cells, cores, start_s, row_s, nodes):
    """T(N) of the module docstring for each node count [s]."""
    total, longest = sum(cells), max(cells)
    return {n: start_s + max(total / (n * cores), longest) + len(cells) * row_s for n in nodes}


def default_binary():
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return (target if target.is_absolute() else ROOT / target) / "release" / "leadpredict"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--binary", type=Path, default=default_binary(),
                   help="the leadpredict CLI (default: the cargo release build)")
    p.add_argument("--gaps", default="6,9,12,18,24")
    p.add_argument("--masses-t", default="40,60")
    p.add_argument("--drafting", default="true,false")
    p.add_argument("--distance-km", type=float, default=30.0)
    p.add_argument("--num-cpus", type=int, default=os.cpu_count(),
                   help="workers of the local Ray cluster and the sweep's threads")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "bench_study")
    p.add_argument("--nodes", default="1,2,4,8,16", help="node counts of the estimate")
    p.add_argument("--repeats", type=int, default=3,
                   help="sweep/study pairs, run alternately; the report gives medians")
    a = p.parse_args(argv)
    a.out = a.out.resolve()
    a.out.mkdir(parents=True, exist_ok=True)
    gaps = [float(x) for x in a.gaps.split(",")]
    masses = [float(x) for x in a.masses_t.split(",")]
    drafting = [x.strip().lower() == "true" for x in a.drafting.split(",")]
    plan = a.out / "plan.toml"
    plan.write_text(lp.sweep_plan(gaps=gaps, masses_t=masses, drafting=drafting,
                                  distance_km=a.distance_km, cc=ROOT / "scenarios/long_haul_cc.toml",
                                  lacc=ROOT / "scenarios/long_haul_lacc.toml"))
    load_before = os.getloadavg()
    env = {**os.environ, "RAYON_NUM_THREADS": str(a.num_cpus)}

    # Alternating runs, so that a slow spell of the machine (a noisy neighbour, a frequency
    # change) falls on both sides instead of on whichever ran second.
    sweep_runs, study_runs = [], []
    results = a.out / "results.csv"
    for _ in range(a.repeats):
        sweep_s, sweep_cpu_s, _ = timed(
            [str(a.binary), "sweep", "--gaps", a.gaps, "--masses-t", a.masses_t, "--drafting",
             a.drafting, "--distance-km", str(a.distance_km), "--out", str(a.out / "sweep")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        sweep_runs.append({"wall_s": sweep_s, "cpu_s": sweep_cpu_s})
        results.unlink(missing_ok=True)
        # Its CPU time is the tasks' own (task_cpu_s): Ray's daemons are not waited-for children.
        study_total_s, _, r = timed(
            [sys.executable, "-m", "leadpredict.study", str(plan), "--address", "local",
             "--num-cpus", str(a.num_cpus), "--out", str(results), "--no-progress"],
            capture_output=True, text=True)
        # "...; 123.4 s wall": the study from its first task to its last row, Ray start excluded.
        study_s = float(r.stdout.rsplit(";", 1)[1].split("s wall")[0])
        with open(results, newline="") as f:
            rows = list(csv.DictReader(f))
        study_runs.append({
            "wall_s": study_s,
            "wall_with_ray_start_s": study_total_s,
            "task_cpu_s_sum": sum(float(row["task_cpu_s"]) for row in rows),
            "task_wall_s": [float(row["task_wall_s"]) for row in rows],
        })
    load_after = os.getloadavg()

    with open(a.out / "sweep" / "sweep.csv", newline="") as f:
        sweep_rows = {key(row): row for row in csv.DictReader(f)}
    with open(results, newline="") as f:
        study_rows = {key(row): row for row in csv.DictReader(f)}
    cells = len(study_rows)
    assert sweep_rows.keys() == study_rows.keys(), "the sweep and the study ran other cells"
    same = all(float(sweep_rows[k][c]) == float(study_rows[k][c]) for k in sweep_rows for c in FUEL)

    def med(runs, field):
        return statistics.median(run[field] for run in runs)

    sweep_s, sweep_cpu_s = med(sweep_runs, "wall_s"), med(sweep_runs, "cpu_s")
    study_s, study_total_s = med(study_runs, "wall_s"), med(study_runs, "wall_with_ray_start_s")
    # The median run's task times for the estimate and the per-cell figures.
    typical = sorted(study_runs, key=lambda run: run["wall_s"])[(len(study_runs) - 1) // 2]
    task_wall = typical["task_wall_s"]
    start_s = study_total_s - study_s
    # Driver time per row: what the study's wall time holds beyond the tasks' perfect packing.
    row_s = max(0.0, study_s - max(sum(task_wall) / a.num_cpus, max(task_wall))) / cells
    nodes = [int(n) for n in a.nodes.split(",")]
    report = {
        "cells": cells,
        "repeats": a.repeats,
        "cores": a.num_cpus,
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in load_after],
        "same_fuel_in_every_cell": same,
        "sweep_wall_s": round(sweep_s, 2),
        "study_wall_s": round(study_s, 2),
        "study_wall_with_ray_start_s": round(study_total_s, 2),
        "overhead": round(study_s / sweep_s - 1, 4),
        "overhead_with_ray_start": round(study_total_s / sweep_s - 1, 4),
        # Each repeat's study against the sweep run just before it.
        "overhead_per_repeat": [round(st["wall_s"] / sw["wall_s"] - 1, 4)
                                for sw, st in zip(sweep_runs, study_runs)],
        "sweep_wall_s_runs": [round(run["wall_s"], 2) for run in sweep_runs],
        "study_wall_s_runs": [round(run["wall_s"], 2) for run in study_runs],
        "sweep_cpu_s": round(sweep_cpu_s, 2),
        "sweep_cpu_s_per_cell_mean": round(sweep_cpu_s / cells, 3),
        "study_task_wall_s_per_cell_median": round(statistics.median(task_wall), 3),
        "study_task_cpu_s_sum": round(med(study_runs, "task_cpu_s_sum"), 2),
        "study_task_cpu_s_per_cell_mean": round(med(study_runs, "task_cpu_s_sum") / cells, 3),
        "ray_start_s": round(start_s, 2),
        "driver_s_per_row": round(row_s, 4),
        "estimate_wall_s_on_n_nodes": {
            n: round(t, 1) for n, t in estimate(task_wall, a.num_cpus, start_s, row_s, nodes).items()
        },
    }
    print(json.dumps(report, indent=2))
    (a.out / "bench.json").write_text(json.dumps(report, indent=2))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
