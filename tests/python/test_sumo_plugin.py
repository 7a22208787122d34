"""End-to-end tests of the SUMO plugin (leadpredict-sumo) on the short hilly scenario.

Run from the repo root: .venv/bin/python -m pytest tests/python/test_sumo_plugin.py
The plugin binary is built with cargo (CARGO_TARGET_DIR is honoured).
"""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios" / "sumo"
# Bumper-to-bumper gap below which the plugin's safety layer brakes (plugin::MIN_SAFE_GAP_M).
MIN_SAFE_GAP_M = 2.0


@pytest.fixture(scope="session")
def plugin_binary():
    subprocess.run(["cargo", "build", "--release", "-p", "leadpredict-sumo"], cwd=REPO, check=True)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    binary = target / "release" / "leadpredict-sumo"
    assert binary.is_file(), binary
    return binary


def run_scenario(binary, config, out):
    return subprocess.run(
        [str(binary), "run", str(SCENARIOS / config), "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
    )


def test_hilly20_end_to_end(plugin_binary, tmp_path):
    res = run_scenario(plugin_binary, "hilly20.toml", tmp_path)
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["collisions"] == []
    # SUMO's own collision output must be empty as well.
    assert "<collision " not in (tmp_path / "collisions.xml").read_text()
    trucks = summary["trucks"]
    assert len(trucks) == 9  # platoons of 3, 4 and 2 trucks in hilly20.rou.xml
    rows = (tmp_path / "trucks.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + len(trucks)
    for t in trucks:
        assert t["arrived"], t["id"]
        assert t["min_gap_m"] > MIN_SAFE_GAP_M, (t["id"], t["min_gap_m"])
        assert t["fuel_model_g"] > 0 and t["fuel_sumo_g"] > 0
    followers = [t for t in trucks if t["controller"] == "acc"]
    leaders = [t for t in trucks if t["controller"] in ("cc", "lacc")]
    assert len(followers) == 6 and len(leaders) == 3
    # Followers keep a gap to their platoon leader: the time-averaged gap is near the 1.5 s time gap at
    # about 80 km/h (5 m + 1.5 s x 22 m/s = 38 m); a lost platoon would show hundreds of metres.
    for t in followers:
        assert 20 < t["mean_gap_m"] < 80, (t["id"], t["mean_gap_m"])


def test_bad_config_names_file_and_field(plugin_binary, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('sumocfg = "hilly20.sumocfg"\n[types.truck_follower]\ncontroller = "acc"\ntime_gapp_s = 1\n')
    res = run_scenario(plugin_binary, bad, tmp_path / "out")
    assert res.returncode != 0
    assert "bad.toml" in res.stderr and "time_gapp_s" in res.stderr, res.stderr


def follower_fuel(binary, config, out):
    res = run_scenario(binary, config, out)
    if res.returncode != 0 and "needs the MPC follower" in res.stderr:
        pytest.skip("the MPC follower does not implement FollowerController in this build yet")
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == []
    followers = [t for t in summary["trucks"] if t["controller"] == "mpc"]
    assert followers
    for t in followers:
        assert t["min_gap_m"] > MIN_SAFE_GAP_M, (t["id"], t["min_gap_m"])
    return sum(t["fuel_model_g"] for t in followers), sum(t["distance_m"] for t in followers)


def test_predictor_saves_fuel_over_constant_speed(plugin_binary, tmp_path):
    fuel_pred, dist_pred = follower_fuel(plugin_binary, "hilly20_mpc_predictor.toml", tmp_path / "pred")
    fuel_cs, dist_cs = follower_fuel(plugin_binary, "hilly20_mpc_constant.toml", tmp_path / "cs")
    assert abs(dist_pred - dist_cs) < 1e-3 * dist_cs
    assert fuel_pred < fuel_cs, (fuel_pred, fuel_cs)
