"""Thousands of random calls with hostile values against each FMU, in a subprocess: the FMU
must neither crash the process nor hang, and must explain its errors through the logger."""

import json
import pathlib
import subprocess
import sys

import pytest

DRIVER = pathlib.Path(__file__).parent / "fmu_hostile.py"


@pytest.mark.parametrize("model,sequences", [("Truck", 1500), ("LeadFollower", 600)])
def test_random_hostile_calls(fmus, model, sequences):
    proc = subprocess.run(
        [sys.executable, str(DRIVER), str(fmus[model]), str(sequences), "20261212"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    # A segfault or abort shows up as a negative return code (the signal).
    assert proc.returncode == 0, f"driver died with {proc.returncode}\n{proc.stderr[-3000:]}"
    stats = json.loads(proc.stdout.strip().splitlines()[-1])
    assert stats["calls"] >= 5 * sequences, stats
    # Most random calls are illegal and refused; each refusal is logged with a reason.
    assert stats["errors"] > stats["calls"] // 4, stats
    assert stats["error_messages"] >= stats["errors"] // 2, stats
    assert stats["unformatted"] == 0, stats
    assert "panicked" not in proc.stderr, proc.stderr[-3000:]
