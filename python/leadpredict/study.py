"""Studies on Ray: `python -m leadpredict.study PLAN.toml [--address local|auto|HOST:PORT]`.

The plan file is the grid of `leadpredict.grid` (scenario files x axes of scenario keys x
values, seeds; `leadpredict sweep` builds the same grid, so the cells are the same runs). Each
cell is one Ray task: `compare` and `simulate` cells run the Rust core in the worker process
(`leadpredict.run_cell`); `sumo` cells run `leadpredict-sumo run` on the cell's scenario file as
a child process of the worker (`run_sumo_cell`; why a child: see there).
Rows are appended to the output file as the tasks finish (CSV: one line per cell, flushed and
synced; Parquet: a dataset directory with one file per cell), so a killed study loses nothing
that finished, and a rerun skips the cells already in the file. A task whose worker died
(killed, out of memory, node lost) is submitted again, up to `--retries` times, and reported;
a cell whose run fails (bad scenario values) is reported with the CLI's message and not retried.
Every row ends with the task's own times, `task_wall_s` and `task_cpu_s` (the run's CPU time,
a SUMO cell's child process included).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import leadpredict

# The binary of `sumo` cells: this variable, else `leadpredict-sumo` on PATH, else the cargo
# release build ($CARGO_TARGET_DIR, else ./target).
SUMO_BINARY_ENV = "LEADPREDICT_SUMO_BIN"


def sumo_binary() -> str:
    """Path of the `leadpredict-sumo` binary that `sumo` cells run."""
    if os.environ.get(SUMO_BINARY_ENV):
        return os.environ[SUMO_BINARY_ENV]
    on_path = shutil.which("leadpredict-sumo")
    if on_path:
        return on_path
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    built = target / "release" / "leadpredict-sumo"
    if built.is_file():
        return str(built.resolve())
    raise leadpredict.LeadpredictError(
        f"run = \"sumo\": no leadpredict-sumo binary ({SUMO_BINARY_ENV} unset, none on PATH, "
        f"none at {built}): build it with `cargo build --release -p leadpredict-sumo`")


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_sumo_cell(plan: str | Path, index: int, binary: str | None = None) -> dict:
    """Runs cell `index` of a `run = "sumo"` plan: `leadpredict-sumo run` (`binary`, default
    `sumo_binary()`) on the cell's scenario file (the base file with the cell's keys, written to
    a temporary directory), with `--seed` when the cell sets `seed`. Returns `cell`, `scenario`,
    `seed`, what summary.json says of the run (`sim_time_s`, `controlled_trucks`, `collisions`),
    the MPC followers' summed fuel (`followers_fuel_g`, our fuel map) and cut-ins
    (`followers_cut_ins`) as `leadpredict-sumo paired` reads them, and the fuel of every
    controller kind (`fuel_g.cc`, ...). A failed run raises LeadpredictError with the plugin's message.

    A child process, not the worker itself: the extension would have to link the plugin's
    libsumocpp, and a worker that has imported SUMO's own `libsumo` Python module (which carries
    its own, statically linked copy of SUMO) would then hold two SUMOs; and a SUMO abort ends the
    child only, so the cell is reported with its message instead of being retried as a lost
    worker (as `leadpredict-sumo paired` runs its seeds). The child's start costs a fraction of
    a second against the seconds to minutes of a SUMO run.
    """
    cell = leadpredict.sumo_cell(plan, index)
    with tempfile.TemporaryDirectory(prefix="lp-sumo-cell-") as tmp:
        scenario = Path(tmp) / "scenario.toml"
        scenario.write_text(cell["toml"])
        out = Path(tmp) / "out"
        cmd = [binary or sumo_binary(), "run", str(scenario), "--out", str(out)]
        if cell["seed"] is not None:
            cmd += ["--seed", str(cell["seed"])]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            lines = [ln for ln in r.stderr.splitlines() if ln.strip()] or [f"exit status {r.returncode}"]
            message = lines[-1].removeprefix("error: ")
            # Name the plan's file and the cell, not the temporary copy.
            message = message.replace(str(scenario), f"{cell['scenario']} (cell `{cell['cell']}`)")
            raise leadpredict.LeadpredictError(message)
        summary = json.loads((out / "summary.json").read_text())
    trucks = summary["trucks"]
    followers = [t for t in trucks if t["controller"] == "mpc"]
    fuel_by_controller: dict[str, float] = {}
    for t in trucks:
        fuel_by_controller[t["controller"]] = fuel_by_controller.get(t["controller"], 0.0) + t["fuel_model_g"]
    return {
        "cell": cell["cell"],
        "scenario": cell["scenario"],
        "seed": cell["seed"],
        "sim_time_s": summary["sim_time_s"],
        "controlled_trucks": summary["controlled_trucks"],
        "collisions": len(summary["collisions"]),
        "followers_fuel_g": sum(t["fuel_model_g"] for t in followers),
        "followers_cut_ins": sum(len(t.get("cut_ins") or []) for t in followers),
        "fuel_g": dict(sorted(fuel_by_controller.items())),
    }


def _run_cell(plan: str, index: int, kind: str, sumo_bin: str | None) -> dict:
    # One task per CPU Ray gave it: the core's own threads (rayon) stay at one, in a SUMO
    # cell's child too.
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    wall, cpu, children = time.monotonic(), time.process_time(), _children_cpu_s()
    if kind == "sumo":
        row = run_sumo_cell(plan, index, sumo_bin)
    else:
        row = leadpredict.run_cell(plan, index)
    row["task_wall_s"] = time.monotonic() - wall
    row["task_cpu_s"] = time.process_time() - cpu + _children_cpu_s() - children
    return row


class CsvSink:
    """Rows appended to a CSV file, one line per finished cell, synced to disk."""

    def __init__(self, path: Path):
        self.path = path
        self.fields = None
        if path.exists() and path.stat().st_size > 0:
            with open(path, newline="") as f:
                self.fields = next(csv.reader(f), None)

    def done(self) -> set[str]:
        if self.fields is None:
            return set()
        with open(self.path, newline="") as f:
            return {row["cell"] for row in csv.DictReader(f) if row.get("cell")}

    def write(self, row: dict) -> None:
        flat = leadpredict.flatten(row)
        new = self.fields is None
        if new:
            self.fields = list(flat)
            self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow(flat)
            f.flush()
            os.fsync(f.fileno())


class ParquetSink:
    """A Parquet dataset directory, one file per finished cell (written, then renamed)."""

    def __init__(self, path: Path):
        self.path = path

    @staticmethod
    def _name(cell: str) -> str:
        return "cell-" + hashlib.sha256(cell.encode()).hexdigest()[:16] + ".parquet"

    def done(self) -> set[str]:
        if not self.path.is_dir():
            return set()
        import pyarrow.parquet as pq

        return {
            pq.read_table(p, columns=["cell"]).column("cell")[0].as_py()
            for p in self.path.glob("cell-*.parquet")
        }

    def write(self, row: dict) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path.mkdir(parents=True, exist_ok=True)
        final = self.path / self._name(row["cell"])
        tmp = final.with_suffix(".tmp")
        pq.write_table(pa.Table.from_pylist([leadpredict.flatten(row)]), tmp)
        os.replace(tmp, final)


def sink_for(path: Path):
    return ParquetSink(path) if path.suffix == ".parquet" else CsvSink(path)


def connect(address: str, num_cpus: int | None):
    import ray

    if address == "local":
        # A cluster of this process's own, on the loopback interface only.
        ray.init(
            num_cpus=num_cpus,
            include_dashboard=False,
            _node_ip_address="127.0.0.1",
            configure_logging=False,
            log_to_driver=False,
        )
    else:
        ray.init(address=address, log_to_driver=False)
    return ray


def run(plan: Path, address: str = "local", out: Path | None = None, retries: int = 3,
        num_cpus: int | None = None, progress: bool = True) -> dict:
    """Runs every cell of `plan` not yet in the output file; returns counts and problems."""
    plan = plan.resolve()
    grid = leadpredict.plan_cells(plan)
    out = out or (Path(grid["out"]) if grid["out"] else None)
    if out is None:
        raise leadpredict.LeadpredictError(f"{plan}: no `out` in the plan: give --out")
    sink = sink_for(out)
    cells = grid["cells"]
    done = sink.done()
    todo = [i for i, c in enumerate(cells) if c["id"] not in done]

    # Found here, before a cluster starts: the same path on every node, as the .venv's.
    sumo_bin = sumo_binary() if grid["run"] == "sumo" and todo else None

    ray = connect(address, num_cpus)
    from ray.exceptions import RayTaskError

    task = ray.remote(num_cpus=1, max_retries=0)(_run_cell)
    pending = {task.remote(str(plan), i, grid["run"], sumo_bin): i for i in todo}
    attempts = {i: 1 for i in todo}
    retried, failed = [], []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), initial=len(cells) - len(todo), unit="cell",
                   desc=plan.name, file=sys.stderr)
    started = time.monotonic()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            i = pending.pop(ref)
            cell = cells[i]["id"]
            try:
                row = ray.get(ref)
            except RayTaskError as e:
                # The run itself failed: the same error on every attempt.
                failed.append((cell, str(e.cause)))
                print(f"study: cell `{cell}` failed: {e.cause}", file=sys.stderr)
            except ray.exceptions.RayError as e:
                if attempts[i] > retries:
                    failed.append((cell, f"worker lost {attempts[i]} times: {e}"))
                    print(f"study: cell `{cell}` given up after {attempts[i]} attempts",
                          file=sys.stderr)
                else:
                    attempts[i] += 1
                    retried.append(cell)
                    print(f"study: cell `{cell}`: worker lost ({type(e).__name__}), "
                          f"retrying (attempt {attempts[i]})", file=sys.stderr)
                    pending[task.remote(str(plan), i, grid["run"], sumo_bin)] = i
                continue
            sink.write(row)
            if bar:
                bar.update(1)
    finally:
        if bar:
            bar.close()
        ray.shutdown()
    return {
        "cells": len(cells),
        "skipped": len(cells) - len(todo),
        "ran": len(todo) - len(failed),
        "retried": retried,
        "failed": failed,
        "wall_s": time.monotonic() - started,
        "out": str(out),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m leadpredict.study", description=__doc__.split("\n")[0])
    p.add_argument("plan", type=Path, help="plan file (TOML), see scenarios/studies/")
    p.add_argument("--address", default="local",
                   help="`local` (start a cluster on this machine, loopback only), `auto` (the "
                        "cluster `ray start` runs here) or HOST:PORT of a cluster's head")
    p.add_argument("--out", type=Path, help="results file, .csv or .parquet (default: the plan's `out`)")
    p.add_argument("--retries", type=int, default=3, help="resubmissions of a cell whose worker died")
    p.add_argument("--num-cpus", type=int, help="CPUs of a `local` cluster (default: all)")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        r = run(a.plan, a.address, a.out, a.retries, a.num_cpus, not a.no_progress)
    except leadpredict.LeadpredictError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"study: {r['cells']} cells: {r['ran']} run, {r['skipped']} already in {r['out']}, "
          f"{len(r['retried'])} retried, {len(r['failed'])} failed; {r['wall_s']:.1f} s wall")
    for cell, why in r["failed"]:
        print(f"  failed: {cell}: {why}")
    return 1 if r["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
