"""scripts/zoo-paired.py on two hand-made zoo-compare directories: the paired changes and the
pooled figures are the ones the compare reports imply, and a directory without reports is refused
by name."""

import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "zoo-paired.py"


def write_run(directory: pathlib.Path, log: str, fuel: dict, fraction):
    """One compare.json as `leadpredict compare` writes it (only the fields the script reads)."""
    run = directory / f"{log}_auto"
    run.mkdir(parents=True)
    modes = [
        {"mode": m, "fuel_kg": f, "fuel_saving_vs_constant": 1 - f / fuel["constant"]}
        for m, f in fuel.items()
    ]
    (run / "compare.json").write_text(json.dumps({"modes": modes, "savings_fraction_of_perfect": fraction}))


def run_script(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True)


def test_pairs_logs_by_name_and_pools_the_tolerance_count(tmp_path):
    base, new = tmp_path / "base", tmp_path / "new"
    # Log a: the predictor 1 % above constant before, 0.5 % below after; log b unchanged.
    write_run(base, "a", {"constant": 10.0, "predictor": 10.1, "perfect": 9.9}, -1.0)
    write_run(new, "a", {"constant": 10.0, "predictor": 9.95, "perfect": 9.9}, 0.5)
    for d in (base, new):
        write_run(d, "b", {"constant": 20.0, "predictor": 19.8, "perfect": 19.6}, 0.5)
    out = run_script(base, "--", new)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "2 logs paired"
    # predictor fuel: -1.485 % on a, 0 on b.
    assert "predictor fuel [%]     mean -0.743" in out.stdout
    # saving: a +1.5 points, b 0.
    assert "saving [points]        mean +0.750" in out.stdout
    base_line = next(l for l in lines if l.startswith("base:"))
    new_line = next(l for l in lines if l.startswith("new:"))
    assert "1 above constant + 0.1 %, worst -1.00 %" in base_line
    assert "0 above constant + 0.1 %, worst 0.50 %" in new_line


def test_a_directory_without_reports_is_named(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    out = run_script(empty)
    assert out.returncode != 0
    assert str(empty) in out.stderr and "compare.json" in out.stderr
