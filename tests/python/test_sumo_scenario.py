"""`leadpredict.SumoScenario`: the plugin's scenario file read by the package as `leadpredict-sumo
run` reads it. A bad file raises LeadpredictError with the message the plugin's CLI prints;
the seed and end time given to `from_toml` act as `run --seed/--end` do."""

import subprocess
from pathlib import Path

import pytest

import leadpredict as lp
from conftest import target_dir

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "sumo" / "hilly20_mpc_predictor.toml"


def test_a_bad_scenario_file_raises_the_plugins_message(tmp_path):
    """Fails if the package words (or loses the file and field of) an error differently from
    the CLI."""
    subprocess.run(["cargo", "build", "--release", "-p", "leadpredict-sumo"], cwd=ROOT, check=True)
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO.read_text().replace('predictor = "auto"', 'predictor = "psychic"')
                   .replace('sumocfg = "hilly20.sumocfg"', f'sumocfg = "{SCENARIO.parent}/hilly20.sumocfg"'))
    cli = subprocess.run([str(target_dir() / "release" / "leadpredict-sumo"), "run", str(bad),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert cli.returncode != 0
    message = cli.stderr.strip().splitlines()[-1].removeprefix("error: ")
    assert str(bad) in message and "predictor" in message, message
    with pytest.raises(lp.LeadpredictError) as e:
        lp.SumoScenario.from_toml(bad)
    assert str(e.value) == message


def test_seed_and_end_override_the_file_as_the_cli_options_do():
    """Fails if the seed does not reach SUMO's command line (the traffic seed) or the sensors,
    or if the end time is not the one asked for."""
    own = lp.SumoScenario.from_toml(SCENARIO)
    assert own.seed == 1 and own.end_s == 1200.0  # the file's seed, the .sumocfg's end
    assert "--seed" not in own.sumo_args()
    s = lp.SumoScenario.from_toml(SCENARIO, seed=7, end_s=60.0)
    assert s.seed == 7 and s.end_s == 60.0
    assert s.sumo_args()[-2:] == ["--seed", "7"]
    assert [s.controller(t) for t in ("truck_lead_cc", "truck_lead_lacc", "truck_follower", "car")] \
        == ["cc", "lacc", "mpc", None]
