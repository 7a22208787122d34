"""The TraCI example (python/examples/traci_hilly20.py) against the Rust plugin on a hilly20 slice.

The example steps SUMO through SUMO's own `libsumo` Python module and drives the trucks the
plugin's scenario file controls with `leadpredict.SumoTruck`; `leadpredict-sumo run` drives the
same trucks through its libsumo shim. Both feed the same Rust controllers and truck model with
the same doubles SUMO reports, in the same order, so every truck's fuel must be the same number:
any difference means the example (or the package) no longer drives SUMO's trucks as the plugin
does. The issue's bound, the MPC followers' fuel within 1 %, is asserted too.
"""

import importlib.util
import json
import subprocess
from pathlib import Path

import pytest

from conftest import target_dir

pytest.importorskip("libsumo", reason="libsumo (pinned in requirements.txt) is not installed")
pytest.importorskip("sumolib", reason="sumolib (pinned in requirements.txt) is not installed")

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "sumo" / "hilly20_mpc_predictor.toml"
# 120 s: all nine controlled trucks have departed (the third platoon at 90-92 s), the first
# platoon is 2.4 km in, through the first climb; CC and LACC leaders and six MPC followers.
END_S = 120.0


def load_example():
    spec = importlib.util.spec_from_file_location(
        "traci_hilly20", ROOT / "python" / "examples" / "traci_hilly20.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def plugin_run(tmp_path_factory):
    """`leadpredict-sumo run` of the scenario over the slice: summary.json's trucks by id."""
    subprocess.run(["cargo", "build", "--release", "-p", "leadpredict-sumo"], cwd=ROOT, check=True)
    out = tmp_path_factory.mktemp("plugin")
    subprocess.run([str(target_dir() / "release" / "leadpredict-sumo"), "run", str(SCENARIO),
                    "--end", str(END_S), "--out", str(out)], cwd=ROOT, check=True,
                   capture_output=True)
    summary = json.loads((out / "summary.json").read_text())
    return summary, {t["id"]: t for t in summary["trucks"]}


def test_traci_example_drives_sumo_trucks_as_the_rust_plugin(plugin_run):
    summary, rust = plugin_run
    py = load_example().run(SCENARIO, end_s=END_S)
    assert set(py["trucks"]) == set(rust), (sorted(py["trucks"]), sorted(rust))
    assert {t["controller"] for t in py["trucks"].values()} == {"cc", "lacc", "mpc"}
    for veh, t in py["trucks"].items():
        assert t["controller"] == rust[veh]["controller"], veh
        assert t["fuel_model_g"] == rust[veh]["fuel_model_g"], (veh, t, rust[veh])
        assert t["distance_m"] == rust[veh]["distance_m"], (veh, t, rust[veh])
    rust_followers = sum(t["fuel_model_g"] for t in rust.values() if t["controller"] == "mpc")
    assert abs(py["followers_fuel_model_g"] / rust_followers - 1) < 0.01
    assert py["collisions"] == len(summary["collisions"]) == 0
