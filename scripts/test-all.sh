#!/usr/bin/env bash
# Sets up and runs every test: Rust unit/integration tests of the whole workspace, lints, the FMU
# packaging, and the Python harnesses (fmpy, libcosim, SUMO).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
SUMO_HOME="$(.venv/bin/python -c 'import sumo, sys; sys.stdout.write(sumo.SUMO_HOME)')"
export SUMO_HOME
export PATH="$PWD/.venv/bin:$PATH"

cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
# Release: the FMU packaging below builds the same release artifacts, so the tests reuse them
# instead of compiling the workspace a second time.
cargo test --release --workspace
# The packed FMUs in target/fmu/ are what the Python harnesses (fmpy, libcosim, SUMO) load.
cargo run -q -p xtask -- fmu
.venv/bin/pytest -q tests/python
