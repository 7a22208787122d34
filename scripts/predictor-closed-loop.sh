#!/usr/bin/env bash
# The closed-loop figures a change of the default predictor moves, for any predictor name, each
# run side by side with `auto` on the same build: `compare` of our own leaders (long_haul_lacc,
# long_haul_cc) and the issue-12 SUMO pairs (hilly20, regional26 held out) against
# constant-speed MPC followers. For the zoo use scripts/zoo-compare.sh, for the open loop
# `leadpredict study generalization --predictors auto,NAME`.
# Usage: scripts/predictor-closed-loop.sh OUT_DIR NAME [SEEDS, default 1-3]
# Needs SUMO_HOME (scripts/setup.sh makes .venv with the SUMO wheel) and the release builds of
# leadpredict and leadpredict-sumo. Writes OUT_DIR/<predictor>/ with the scenario copies and
# each run's output, and prints one line per figure and predictor.
set -euo pipefail
out=${1:?usage: scripts/predictor-closed-loop.sh OUT_DIR NAME [SEEDS]}
name=${2:?usage: scripts/predictor-closed-loop.sh OUT_DIR NAME [SEEDS]}
seeds=${3:-1-3}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${LEADPREDICT:-$root/target/release/leadpredict}
sumo=${LEADPREDICT_SUMO:-$root/target/release/leadpredict-sumo}
: "${SUMO_HOME:?set SUMO_HOME (e.g. from .venv: python -c 'import sumo; print(sumo.SUMO_HOME)')}"
out=$(realpath -m "$out")
mkdir -p "$out"

# A copy of scenario $1 with the predictor set to $2 and relative paths made absolute (the
# copies live elsewhere): `road` for the core's files, `sumocfg` for SUMO's.
with_predictor() {
  local src=$1 predictor=$2 dir
  dir=$(dirname "$src")
  awk -v dir="$dir" -v p="$predictor" '
    /^(road|sumocfg) *= *"[^\/]/ { sub(/"/, "\"" dir "/") }
    /^predictor *=/ && p != "" { sub(/"[^"]*"/, "\"" p "\"") }
    { print }' "$src"
}

for predictor in auto "$name"; do
  dir="$out/$predictor"
  mkdir -p "$dir"
  for leader in lacc cc; do
    with_predictor "$root/scenarios/long_haul_$leader.toml" "$predictor" > "$dir/long_haul_$leader.toml"
    "$bin" compare "$dir/long_haul_$leader.toml" --out "$dir/long_haul_$leader" > "$dir/long_haul_$leader.txt"
    python3 - "$dir/long_haul_$leader/compare.json" "$predictor" "long_haul_$leader" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
m = {x["mode"]: x for x in r["modes"]}
print("%-12s %-16s predictor %.3f kg, constant %.3f, perfect %.3f: %.3f of perfect, min gap %.2f m, %d collisions" % (
    sys.argv[2], sys.argv[3], m["predictor"]["fuel_kg"], m["constant"]["fuel_kg"], m["perfect"]["fuel_kg"],
    r["savings_fraction_of_perfect"], min(x["min_gap_m"] for x in m.values()),
    sum(x["collisions"] for x in m.values())))
PY
  done
  for net in hilly20 regional26; do
    with_predictor "$root/scenarios/sumo/${net}_mpc_constant.toml" "" > "$dir/${net}_constant.toml"
    with_predictor "$root/scenarios/sumo/${net}_mpc_predictor.toml" "$predictor" > "$dir/${net}_predictor.toml"
    "$sumo" paired "$dir/${net}_constant.toml" "$dir/${net}_predictor.toml" --seeds "$seeds" \
      --out "$dir/$net" > "$dir/$net.txt"
    python3 - "$dir/$net/paired.json" "$predictor" "$net" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s = d["saving"]
print("%-12s %-16s saving %.2f %% [%.2f, %.2f] over %d seeds (%s); highest brake ratio %.2f" % (
    sys.argv[2], sys.argv[3], 100 * s["mean"], 100 * s["ci95_low"], 100 * s["ci95_high"], s["n"],
    " / ".join("%.2f" % (100 * x["saving"]) for x in d["seeds"]),
    max(x["treatment"]["brake_rule"]["max_ratio"] for x in d["seeds"])))
PY
    grep '^braking over' "$dir/$net.txt" | sed "s/^/$(printf '%-12s %-16s ' "$predictor" "$net")/"
  done
done
