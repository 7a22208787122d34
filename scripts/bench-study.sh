#!/usr/bin/env bash
# The Ray study runner against `leadpredict sweep` on the same cells, side by side
# (python/benchmarks/sweep_vs_study.py): builds the CLI, then runs both and prints both wall
# times, per-cell medians, the overhead ratio and the estimate on N nodes (out/bench_study/bench.json).
#   scripts/bench-study.sh                      # the 40-cell benchmark (an idle machine, ~10 min)
#   scripts/bench-study.sh --gaps 12,24 --masses-t 40 --drafting true --distance-km 4 --out out/bench_small
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --bin leadpredict
exec .venv/bin/python python/benchmarks/sweep_vs_study.py "$@"
