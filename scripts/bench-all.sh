#!/usr/bin/env bash
# Every benchmark behind a README figure, one after the other, so that one idle spell of the
# machine measures them all side by side. Logs (each command's full output) go to OUT
# (default out/bench-all); the load average is written before and after each one, since only
# an idle machine gives wall times worth comparing.
#   scripts/bench-all.sh                 # about 25 min on 2 idle cores
#   scripts/bench-all.sh --quick         # the MPC, predictor and compare/sweep timings only
set -euo pipefail
cd "$(dirname "$0")/.."
out=out/bench-all
quick=false
for a in "$@"; do
  case "$a" in
    --quick) quick=true ;;
    --out=*) out="${a#--out=}" ;;
    *) echo "usage: scripts/bench-all.sh [--quick] [--out=DIR]" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
SUMO_HOME="$(.venv/bin/python -c 'import sumo, sys; sys.stdout.write(sumo.SUMO_HOME)')"
export SUMO_HOME
cargo build --release -q --workspace --all-targets
bin=target/release

run() { # NAME COMMAND...: the command's output in OUT/NAME.log, its wall time and the load
  local name=$1; shift
  local load0 t0 t1
  load0=$(cut -d' ' -f1-3 /proc/loadavg)
  t0=$(date +%s.%N)
  "$@" >"$out/$name.log" 2>&1
  t1=$(date +%s.%N)
  printf '%-22s %8.1f s wall   load before %s, after %s\n' "$name" "$(awk "BEGIN{print $t1 - $t0}")" \
    "$load0" "$(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$out/summary.txt"
}

: >"$out/summary.txt"
run mpc cargo bench -q --bench mpc -- --warm-up-time 1 --measurement-time 3
run predict cargo bench -q --bench predict -- --warm-up-time 1 --measurement-time 3
run compare_lacc "$bin/leadpredict" compare scenarios/long_haul_lacc.toml --out "$out/compare_lacc"
run compare_cc "$bin/leadpredict" compare scenarios/long_haul_cc.toml --out "$out/compare_cc"
run sweep "$bin/leadpredict" sweep --out "$out/sweep"
if ! $quick; then
  run sumo_bench_05 "$bin/leadpredict-sumo" bench --trucks 100 --hours 1 --out "$out/sumo05"
  run sumo_bench_05_constant "$bin/leadpredict-sumo" bench --trucks 100 --hours 1 \
    --predictor constant --out "$out/sumo05_constant"
  run sumo_bench_01 "$bin/leadpredict-sumo" bench --trucks 100 --hours 1 --step-length 0.1 \
    --out "$out/sumo01"
  run bench_study .venv/bin/python python/benchmarks/sweep_vs_study.py --out "$out/bench_study"
fi
# The lines the README quotes, gathered.
grep -h "one step\|median" "$out/mpc.log" | grep -v "^Benchmarking" | head -20 || true
grep -h "real time\|MPC followers\|perfect balance\|CPU" "$out"/sumo*.log 2>/dev/null || true
cat "$out/summary.txt"
