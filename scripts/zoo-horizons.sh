#!/usr/bin/env bash
# Open-loop prediction error by lead time behind the zoo's leaders, one predictor:
#   scripts/zoo-horizons.sh [OUT_DIR] [PREDICTOR]     (default: out/zoo-horizons auto)
# Environment:
#   ZOO_SPLIT = holdout (default) | tune    which half of zoo.csv (`split`) to score
#   LEADPREDICT = the binary (default: target/release/leadpredict, built here)
# Runs `leadpredict evaluate` (trained until 1200 s) on every log of the split and prints, per
# log and as medians and means over the logs, the predictor's RMSE divided by constant speed's
# over the lead times 1-10 s, 11-30 s and 60-150 s. The fuel is decided mostly in the first 30 s
# (README, "How far ahead the fuel is decided"); `study generalization` reports 60-150 s only.
# Logs too short to score a band are skipped and named.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-out/zoo-horizons}")"
predictor="${2:-auto}"
split="${ZOO_SPLIT:-holdout}"
case "$split" in tune | holdout) ;; *) echo "ZOO_SPLIT must be tune or holdout, got '$split'" >&2; exit 2 ;; esac
if [ -z "${LEADPREDICT:-}" ]; then
  cargo build --release -q
  bin="${CARGO_TARGET_DIR:-target}/release/leadpredict"
else
  bin="$LEADPREDICT"
fi
mkdir -p "$out"
"$bin" zoo --out "$out/zoo" >/dev/null
mapfile -t rows < <(awk -F, -v s="$split" 'NR > 1 && $NF == s {print $1 "," $2}' "$out/zoo/zoo.csv" | sort -u)
for row in "${rows[@]}"; do
  log="${row%%,*}"
  road_file="${row#*,}"
  road="$PWD/scenarios/roads/$road_file"
  [ -f "$road" ] || road="$out/zoo/$road_file"
  if ! "$bin" evaluate --log "$out/zoo/$log" --road "$road" --predictor "$predictor" \
      --out "$out/${log%.csv}" > "$out/${log%.csv}.txt" 2>&1; then
    echo "${log%.csv}: $(head -1 "$out/${log%.csv}.txt")"
  fi
done
python3 - "$out" "$predictor" "$split" <<'PY'
import glob, json, math, os, statistics, sys

out, predictor, split = sys.argv[1:4]
bands = [(1, 10), (11, 30), (60, 150)]


def rms(steps, lo, hi):
    v = [x for x in steps[lo - 1:hi] if x is not None and not math.isnan(x)]
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else None


ratios = []
print("%-40s %8s %8s %8s" % ("leader", "1-10 s", "11-30 s", "60-150 s"))
for path in sorted(glob.glob(os.path.join(out, "*", "evaluation.json"))):
    h = json.load(open(path))["horizon_mode"]
    name = os.path.basename(os.path.dirname(path))
    r = []
    for lo, hi in bands:
        a, c = rms(h["rmse_by_step"], lo, hi), rms(h["constant_rmse_by_step"], lo, hi)
        r.append(a / c if a is not None and c else None)
    if None in r:
        print("%-40s skipped: too short to score every band" % name)
        continue
    ratios.append(r)
    print("%-40s %8.3f %8.3f %8.3f" % (name, *r))
for what, f in (("median", statistics.median), ("mean", statistics.mean)):
    print("%-40s %8.3f %8.3f %8.3f" % (
        "%s over %d %s logs (%s)" % (what, len(ratios), split, predictor),
        *[f(x[i] for x in ratios) for i in range(len(bands))]))
PY
