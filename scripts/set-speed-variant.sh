#!/usr/bin/env bash
# The hilly20 pair (predictor vs constant-speed MPC followers, paired by seed) with the CC and
# LACC leaders at other set speeds than the followers' own 80 km/h, which is also what the
# followers' truck prior assumes until it has seen the leader cruise: a check that the SUMO
# figures do not rest on leaders driving like the followers.
# Usage: scripts/set-speed-variant.sh OUT_DIR [V_CC_KMH, default 85] [V_DHSC_KMH, default V_CC + 4] [SEEDS, default 1-3]
# Writes OUT_DIR/{constant,predictor}.toml (copies of the hilly20 pair with the leaders' speeds
# set), the paired run (OUT_DIR/paired.txt, paired.json, seed_N/...) and prints its summary.
set -euo pipefail
out=${1:?usage: scripts/set-speed-variant.sh OUT_DIR [V_CC_KMH] [V_DHSC_KMH] [SEEDS]}
v_cc=${2:-85}
v_dhsc=${3:-$((v_cc + 4))}
seeds=${4:-1-3}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${LEADPREDICT_SUMO:-$root/target/release/leadpredict-sumo}
mkdir -p "$out"
for arm in constant predictor; do
  # The copies live elsewhere: point sumocfg at the bundled file; set the speeds of the two
  # leader types only (the followers keep theirs).
  awk -v dir="$root/scenarios/sumo" -v vcc="$v_cc" -v vd="$v_dhsc" '
    /^sumocfg *=/ { sub(/"[^"]*"/, "\"" dir "/hilly20.sumocfg\"") }
    /^\[/ { leader = ($0 ~ /^\[types\.truck_lead_(cc|lacc)\]/) }
    leader && /^v_cc_kmh *=/ { print "v_cc_kmh = " vcc; next }
    leader && /^v_dhsc_kmh *=/ { print "v_dhsc_kmh = " vd; next }
    { print }' "$root/scenarios/sumo/hilly20_mpc_$arm.toml" > "$out/$arm.toml"
done
grep -q "^v_cc_kmh = $v_cc$" "$out/predictor.toml" || { echo "no leader speeds set in $out/predictor.toml" >&2; exit 1; }
"$bin" paired "$out/constant.toml" "$out/predictor.toml" --seeds "$seeds" --out "$out" > "$out/paired.txt"
tail -n 6 "$out/paired.txt"
