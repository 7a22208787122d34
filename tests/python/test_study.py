"""The Ray study runner (`python -m leadpredict.study`) on a real Ray cluster of this machine:
a head with 2 CPUs on the loopback interface (so 2 worker processes run the cells), started
and stopped by the test. While the study runs, the test kills one worker in the middle of a
cell; the study must resubmit that cell, report it, and end with every cell exactly once. A
rerun must skip every cell. Fails if a killed task is lost or written twice, or if the rerun
runs anything again."""

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import secrets

import pytest

import leadpredict as lp

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def plan_file(tmp_path):
    # 16 cells of compare on the first 4 km (a second or two each): 8 gaps x 2 seeds.
    plan = tmp_path / "plan.toml"
    plan.write_text(f"""run = "compare"
scenarios = ["{ROOT}/scenarios/long_haul_cc.toml"]
seeds = [1, 2]
out = "results.csv"
[set]
"sim.distance_m" = 4000.0
"compare.train_until_s" = 60.0
[[axis]]
keys = ["follower.desired_gap_m", "follower.initial_gap_m"]
values = [12.0, 15.0, 18.0, 21.0, 24.0, 30.0, 36.0, 48.0]
""")
    return plan


def running_cell_pids():
    """Worker processes running a cell (Ray titles a busy worker `ray::<task name>`)."""
    out = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True).stdout
    return [int(line.split(None, 1)[0]) for line in out.splitlines()
            if "ray::_run_cell" in line and "grep" not in line]


# Ray's token authentication on, with a token of this test's own (not ~/.ray's), passed to the
# head, the status probe and the study through the environment.
RAY_ENV = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(16)}


@pytest.fixture
def cluster():
    """`ray start --head --block` on 127.0.0.1 with 2 CPUs and a temp dir of its own; stopped
    by ending that process (it stops what it started), not by `ray stop` (which would stop
    other users' clusters on this machine)."""
    port = free_port()
    # Short: Ray's socket paths live under it.
    temp = Path(tempfile.mkdtemp(prefix="lpray", dir="/tmp"))
    head = subprocess.Popen(
        [str(VENV_BIN / "ray"), "start", "--head", "--block", "--node-ip-address=127.0.0.1",
         f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
         "--disable-usage-stats", f"--temp-dir={temp}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=RAY_ENV)
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            probe = subprocess.run([str(VENV_BIN / "ray"), "status", f"--address={address}"],
                                   capture_output=True, text=True, env=RAY_ENV)
            if probe.returncode == 0 and "Active:" in probe.stdout:
                break
            assert head.poll() is None, "ray start exited"
            assert time.monotonic() < deadline, probe.stderr
            time.sleep(1)
        yield address
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)


def test_study_survives_a_killed_task_on_a_two_worker_cluster(cluster, tmp_path):
    plan = plan_file(tmp_path)
    cells = [c["id"] for c in lp.plan_cells(plan)["cells"]]
    assert len(cells) == 16
    cmd = [sys.executable, "-m", "leadpredict.study", str(plan), "--address", cluster,
           "--no-progress"]
    study = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=RAY_ENV)
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and study.poll() is None and time.monotonic() < deadline:
        pids = running_cell_pids()
        if pids:
            os.kill(pids[0], signal.SIGKILL)
            killed = pids[0]
        time.sleep(0.05)
    out, err = study.communicate(timeout=300)
    assert study.returncode == 0, out + err
    assert killed is not None, "no running cell was seen to kill"
    assert "retrying" in err, err
    with open(tmp_path / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["cell"] for r in rows) == sorted(cells), "every cell exactly once"
    for r in rows:
        assert int(r["collisions"]) == 0
        assert float(r["fuel_constant_kg"]) > 0
    # The sweep's columns, from the same function.
    assert list(rows[0])[:6] == ["cell", "scenario", "leader", "desired_gap_m",
                                 "follower_mass_t", "drafting"]

    before = (tmp_path / "results.csv").read_text()
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300,
                           env=RAY_ENV)
    assert again.returncode == 0, again.stderr
    assert "0 run, 16 already in" in again.stdout, again.stdout
    assert (tmp_path / "results.csv").read_text() == before


@pytest.mark.parametrize("name", ["rows.csv", "rows.parquet"])
def test_sinks_keep_every_finished_row_for_a_rerun(tmp_path, name):
    """Both output formats: rows written one by one are all there for a fresh reader (what a
    rerun after a crash sees) and load as one table. Fails if a row is buffered instead of
    written (CSV) or left under its temporary name (Parquet)."""
    from leadpredict.study import sink_for

    pandas = pytest.importorskip("pandas")
    sink = sink_for(tmp_path / name)
    rows = [{"cell": f"c{i}", "scenario": "s.toml", "fuel_kg": 1.5 + i, "nested": {"a": i}}
            for i in range(3)]
    for row in rows:
        sink.write(row)
    assert sink_for(tmp_path / name).done() == {"c0", "c1", "c2"}
    table = (pandas.read_parquet(tmp_path / name) if name.endswith(".parquet")
             else pandas.read_csv(tmp_path / name))
    assert sorted(table["cell"]) == ["c0", "c1", "c2"]
    assert sorted(table["nested.a"]) == [0, 1, 2]


@pytest.fixture(scope="module")
def sumo_binary():
    subprocess.run(["cargo", "build", "--release", "-p", "leadpredict-sumo"], cwd=ROOT, check=True)
    from conftest import target_dir

    return target_dir() / "release" / "leadpredict-sumo"


def test_sumo_cells_run_the_plugin_with_each_cells_seed(cluster, sumo_binary, tmp_path):
    """A `run = "sumo"` plan of 2 cells (seeds 1 and 2, the first 30 s of hilly20: the first
    platoon's leader and two MPC followers) on the 2-worker cluster. Each row must be what
    `leadpredict-sumo run --seed N --end 30` gives by itself, to the bit: fails if the study
    drops the cell's seed (SUMO's traffic seed) or its keys (`end_s`), or reads another run."""
    plan = tmp_path / "sumo_plan.toml"
    plan.write_text(f"""run = "sumo"
scenarios = ["{ROOT}/scenarios/sumo/hilly20_mpc_predictor.toml"]
seeds = [1, 2]
out = "sumo.csv"
[set]
end_s = 30.0
""")
    env = {**RAY_ENV, "LEADPREDICT_SUMO_BIN": str(sumo_binary)}
    r = subprocess.run([sys.executable, "-m", "leadpredict.study", str(plan), "--address",
                        cluster, "--no-progress"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=600, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    with open(tmp_path / "sumo.csv", newline="") as f:
        rows = {int(row["seed"]): row for row in csv.DictReader(f)}
    assert sorted(rows) == [1, 2]
    for seed, row in rows.items():
        out = tmp_path / f"direct_{seed}"
        subprocess.run([str(sumo_binary), "run", str(ROOT / "scenarios/sumo/hilly20_mpc_predictor.toml"),
                        "--seed", str(seed), "--end", "30", "--out", str(out)], check=True,
                       capture_output=True)
        summary = json.loads((out / "summary.json").read_text())
        followers = [t for t in summary["trucks"] if t["controller"] == "mpc"]
        assert len(followers) == 2, summary["trucks"]
        assert float(row["followers_fuel_g"]) == sum(t["fuel_model_g"] for t in followers), seed
        assert float(row["sim_time_s"]) == summary["sim_time_s"] == pytest.approx(30.0, abs=0.1)
        assert int(row["collisions"]) == 0
        assert float(row["task_cpu_s"]) > 0


def test_a_bad_sumo_cell_names_the_plan_file_and_cell(sumo_binary, tmp_path):
    """A key the plugin refuses: the error is the plugin's, naming the base file and the cell
    (not the temporary copy the cell ran from)."""
    from leadpredict.study import run_sumo_cell

    plan = tmp_path / "bad.toml"
    plan.write_text(f"""run = "sumo"
scenarios = ["{ROOT}/scenarios/sumo/hilly20_mpc_predictor.toml"]
[set]
radar_range_m = -5.0
""")
    with pytest.raises(lp.LeadpredictError, match=r"hilly20_mpc_predictor.toml \(cell .*radar_range_m"):
        run_sumo_cell(plan, 0, str(sumo_binary))


def test_sweep_plan_is_the_default_sweeps_grid(tmp_path):
    """`leadpredict.sweep_plan()` (the benchmark's plan) has the cells of
    scenarios/studies/sweep.toml, which tests/sweep.rs checks against `leadpredict sweep`:
    fails if the plan text loses a key, an axis value or the scenario order."""
    plan = tmp_path / "sweep_plan.toml"
    plan.write_text(lp.sweep_plan(cc=ROOT / "scenarios/long_haul_cc.toml",
                                  lacc=ROOT / "scenarios/long_haul_lacc.toml"))
    ours = lp.plan_cells(plan)["cells"]
    theirs = lp.plan_cells(ROOT / "scenarios/studies/sweep.toml")["cells"]
    assert [(c["id"], c["overrides"]) for c in ours] == [(c["id"], c["overrides"]) for c in theirs]
    assert [Path(c["scenario"]).resolve() for c in ours] == [
        Path(c["scenario"]).resolve() for c in theirs]
