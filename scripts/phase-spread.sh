#!/usr/bin/env bash
# Issue 12's solve-phase check: the hilly20 saving (predictor vs constant-speed MPC followers,
# paired by seed) under each solve-phase schedule at SUMO steps of 0.1 s and 0.5 s.
# Usage: scripts/phase-spread.sh OUT_DIR [SEEDS, default 1-3]
# Writes OUT_DIR/<step>_<schedule>/{constant,predictor}.toml (copies of the hilly20 pair with the
# schedule and step set), each pair's paired.json, and prints the saving per cell and the spread.
set -euo pipefail
out=${1:?usage: scripts/phase-spread.sh OUT_DIR [SEEDS]}
seeds=${2:-1-3}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${LEADPREDICT_SUMO:-$root/target/release/leadpredict-sumo}
mkdir -p "$out"
for step in 0.1 0.5; do
  for schedule in round_robin off random; do
    cell="$out/step${step}_$schedule"
    mkdir -p "$cell"
    for arm in constant predictor; do
      src="$root/scenarios/sumo/hilly20_mpc_$arm.toml"
      # The copies live elsewhere: point sumocfg at the bundled file; keys go before the first table.
      awk -v dir="$root/scenarios/sumo" -v step="$step" -v schedule="$schedule" '
        /^sumocfg *=/ { sub(/"[^"]*"/, "\"" dir "/hilly20.sumocfg\"") }
        /^control_period_s *=/ { next }
        /^solve_phases *=/ { next }
        /^\[/ && !done { print "control_period_s = " step; print "solve_phases = \"" schedule "\"";
                         print "sumo_args = [\"--step-length\", \"" step "\"]"; done = 1 }
        { print }' "$src" > "$cell/$arm.toml"
    done
    "$bin" paired "$cell/constant.toml" "$cell/predictor.toml" --seeds "$seeds" --out "$cell" > "$cell/paired.txt"
    echo "step $step s, $schedule: $(grep '^saving over' "$cell/paired.txt")"
  done
done
python3 - "$out" <<'PY'
import json, sys, pathlib
out = pathlib.Path(sys.argv[1])
for step in ("0.1", "0.5"):
    means = {}
    for schedule in ("round_robin", "off", "random"):
        d = json.load(open(out / f"step{step}_{schedule}" / "paired.json"))
        means[schedule] = 100 * d["saving"]["mean"]
    spread = max(means.values()) - min(means.values())
    print(f"step {step} s: " + " / ".join(f"{k} {v:.2f} %" for k, v in means.items()) + f"; spread {spread:.2f} points")
PY
