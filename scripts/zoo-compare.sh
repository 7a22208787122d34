#!/usr/bin/env bash
# compare behind recorded zoo leaders, one run per predictor:
#   scripts/zoo-compare.sh [OUT_DIR] [PREDICTORS...]     (default: out/zoo-compare auto ensemble)
# Environment:
#   ZOO_SPLIT = holdout (default) | tune | all    which half of zoo.csv (`split`) to drive behind
#   ZOO_SEED  = the zoo's seed (`leadpredict zoo --seed`, default 1): another seed draws other trucks
#               and radar noise, a zoo no choice here was tuned on
#   ZOO_ROADS = long_haul (default)         a regular expression on the road file names, e.g.
#               'long_haul|hilly' (the regional road is 26 km: shorter than the 1200 s training)
#   ZOO_MPC   = TOML lines for an `[mpc]` table, e.g. 'band_fallback = false'
#   LEADPREDICT = the binary (default: target/release/leadpredict, built here)
#   ZOO_COMPARE = TOML lines for a `[compare]` table, e.g. 'perfect_reach_s = 30' (the perfect
#               column is then an oracle that knows the leader only that far ahead)
# Writes the zoo (leadpredict zoo), one scenario per (leader, predictor) built from
# scenarios/long_haul_lacc.toml with `[leader] log = ...` and the log's road, and prints the
# whole-trip fuel of constant / predictor / perfect, the savings against constant, the fraction
# of perfect, the predictor's and constant's prediction RMSE, min gap and collisions.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-out/zoo-compare}")"
shift || true
predictors=("$@")
[ ${#predictors[@]} -gt 0 ] || predictors=(auto ensemble)
split="${ZOO_SPLIT:-holdout}"
roads="${ZOO_ROADS:-long_haul}"
case "$split" in tune | holdout | all) ;; *) echo "ZOO_SPLIT must be tune, holdout or all, got '$split'" >&2; exit 2 ;; esac
if [ -z "${LEADPREDICT:-}" ]; then
  cargo build --release -q
  bin="${CARGO_TARGET_DIR:-target}/release/leadpredict"
else
  bin="$LEADPREDICT"
fi
mkdir -p "$out"
"$bin" zoo --out "$out/zoo" --seed "${ZOO_SEED:-1}" >/dev/null
# zoo.csv: log, road, ..., split. The VECTO roads are bundled, the synthetic ones written beside the logs.
mapfile -t rows < <(awk -F, -v s="$split" -v r="$roads" 'NR > 1 && (s == "all" || $NF == s) && $2 ~ r {print $1 "," $2}' "$out/zoo/zoo.csv" | sort -u)
printf '%-40s %-9s %9s %9s %9s %8s %8s %8s %6s %6s %7s %4s\n' leader predictor constant predictor perfect saving perfect fraction rmse rmse_c min_gap coll
for row in "${rows[@]}"; do
  log="${row%%,*}"
  road_file="${row#*,}"
  road="$PWD/scenarios/roads/$road_file"
  [ -f "$road" ] || road="$out/zoo/$road_file"
  for p in "${predictors[@]}"; do
    name="${log%.csv}_$p"
    {
      sed -e "s#^road = .*#road = \"$road\"#" \
          -e "s#^controller = \"lacc\"#log = \"$out/zoo/$log\"#" \
          -e "/^v_cc_kmh\|^v_dhsc_kmh/d" \
          -e "s#^predictor = .*#predictor = \"$p\"#" \
          -e "s#^name = .*#name = \"$name\"#" scenarios/long_haul_lacc.toml
      if [ -n "${ZOO_MPC:-}" ]; then printf '\n[mpc]\n%s\n' "$ZOO_MPC"; fi
      if [ -n "${ZOO_COMPARE:-}" ]; then printf '\n[compare]\n%s\n' "$ZOO_COMPARE"; fi
    } > "$out/$name.toml"
    if ! "$bin" compare "$out/$name.toml" --out "$out/$name" > "$out/$name.txt" 2>&1; then
      printf '%-40s %-9s %s\n' "${log%.csv}" "$p" "$(head -1 "$out/$name.txt")"
      continue
    fi
    python3 - "$out/$name/compare.json" "${log%.csv}" "$p" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
m = {x["mode"]: x for x in r["modes"]}
c, q, f = (m[k] for k in ("constant", "predictor", "perfect"))
print("%-40s %-9s %9.3f %9.3f %9.3f %7.2f%% %7.2f%% %8.2f %6.3f %6.3f %7.2f %4d" % (
    sys.argv[2], sys.argv[3], c["fuel_kg"], q["fuel_kg"], f["fuel_kg"],
    100 * q["fuel_saving_vs_constant"], 100 * f["fuel_saving_vs_constant"],
    # None where perfect information saves nothing (the follower lost its leader before the test period)
    float("nan") if r["savings_fraction_of_perfect"] is None else r["savings_fraction_of_perfect"],
    q["prediction_rmse_mps"], c["prediction_rmse_mps"],
    min(x["min_gap_m"] for x in m.values()), sum(x["collisions"] for x in m.values())))
PY
  done
done
# Per predictor over this run's logs with a fraction of perfect (not those where the follower lost
# its leader before the test period, so that perfect information saved nothing): the median
# fraction, on the long-haul road alone too, and the mean and smallest whole-trip saving.
python3 - "$out" "${predictors[@]}" -- "${rows[@]}" <<'PY'
import json, math, os, statistics, sys
args = sys.argv[1:]
split = args.index("--")
out, predictors, rows = args[0], args[1:split], args[split + 1:]
for p in predictors:
    fr, sv, lh, n = [], [], [], 0
    for row in rows:
        log = row.split(",")[0][: -len(".csv")]
        path = os.path.join(out, f"{log}_{p}", "compare.json")
        if not os.path.exists(path):
            continue
        r = json.load(open(path))
        m = {x["mode"]: x for x in r["modes"]}
        f = r["savings_fraction_of_perfect"]
        n += 1
        if f is None or not math.isfinite(f):
            continue  # perfect information saved nothing: the follower lost its leader
        sv.append(100 * m["predictor"]["fuel_saving_vs_constant"])
        fr.append(f)
        if "long_haul" in log:
            lh.append(f)
    if not fr:
        continue
    med = lambda v: "%.3f" % statistics.median(v) if v else "-"
    print("%-9s %d of %d logs with a fraction: median fraction %s, long haul %s (%d logs); mean saving %.3f %%, smallest %.2f %%" % (
        p, len(fr), n, med(fr), med(lh), len(lh), statistics.mean(sv), min(sv)))
PY
