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
cargo test --workspace
if [ -d xtask ] && grep -q '"fmu"' xtask/src/main.rs 2>/dev/null; then
  cargo run -q -p xtask -- fmu
fi
if compgen -G "tests/python/test_*.py" >/dev/null; then
  .venv/bin/pytest -q tests/python
fi
