"""Shared fixtures of the Python tests: the packed FMUs (built on demand) and the reference tool."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = ("Truck", "LeadFollower")
# Sources whose change makes the packed FMUs stale.
SOURCES = ("fmu/src", "src", "modelDescription", "xtask/src", "scenarios/roads")


def target_dir() -> pathlib.Path:
    t = os.environ.get("CARGO_TARGET_DIR")
    if not t:
        return ROOT / "target"
    p = pathlib.Path(t)
    return p if p.is_absolute() else ROOT / p


def _newest_source() -> float:
    newest = 0.0
    for d in SOURCES:
        for p in (ROOT / d).rglob("*"):
            if p.is_file():
                newest = max(newest, p.stat().st_mtime)
    return newest


@pytest.fixture(scope="session")
def fmus() -> dict:
    """Paths of Truck.fmu and LeadFollower.fmu; runs `cargo run -p xtask -- fmu` when they are
    missing or older than their sources."""
    paths = {m: target_dir() / "fmu" / f"{m}.fmu" for m in MODELS}
    newest = _newest_source()
    if any(not p.exists() or p.stat().st_mtime < newest for p in paths.values()):
        subprocess.run(["cargo", "run", "-q", "-p", "xtask", "--", "fmu"], cwd=ROOT, check=True)
    for p in paths.values():
        assert p.exists(), f"{p} was not built"
    return paths


@pytest.fixture(scope="session")
def reference_tool(fmus) -> pathlib.Path:
    """The in-process reference binary (built by the same release build as the FMUs)."""
    tool = target_dir() / "release" / "fmu-reference"
    assert tool.exists(), f"{tool} missing: run `cargo run -p xtask -- fmu`"
    return tool
