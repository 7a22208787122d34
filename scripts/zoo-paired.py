#!/usr/bin/env python3
"""Pairs two builds' (or two settings') zoo-compare runs log by log.

    scripts/zoo-paired.py BASE_DIR... -- NEW_DIR...

Each DIR is an output directory of scripts/zoo-compare.sh (one zoo draw and split); the i-th NEW_DIR is
paired with the i-th BASE_DIR, and a log with the same name in both. Prints, per mode, the mean change of
the whole-trip fuel [%] with its spread, the change of the predictor's saving over constant [points], and
for each side the pooled figures: the median fraction of perfect over logs where perfect information saves
>= 0.1 %, the mean saving, the logs above constant + 0.1 %, the worst log and the sum of the losses beyond
that tolerance. A single side (no `--`) prints only its pooled figures.
"""
import glob
import json
import os
import statistics
import sys

MODES = ("constant", "predictor", "perfect")
TOLERANCE = -0.1  # issue 11: never above constant + 0.1 %


def load(directory):
    """{log name: {mode: record}} and the fraction of perfect, from DIR/*/compare.json."""
    runs = {}
    for path in sorted(glob.glob(os.path.join(directory, "*", "compare.json"))):
        report = json.load(open(path))
        modes = {m["mode"]: m for m in report["modes"]}
        runs[os.path.basename(os.path.dirname(path))] = (modes, report["savings_fraction_of_perfect"])
    if not runs:
        sys.exit(f"{directory}: no */compare.json (not a zoo-compare output directory)")
    return runs


def pooled(loaded):
    """The pooled figures of already loaded directories (`load`'s results)."""
    runs = [r for d in loaded for r in d.values()]
    saving = [100 * m["predictor"]["fuel_saving_vs_constant"] for m, _ in runs]
    fractions = [f for m, f in runs if f is not None and 100 * m["perfect"]["fuel_saving_vs_constant"] >= 0.1]
    bad = [s for s in saving if s < TOLERANCE]
    median = statistics.median(fractions) if fractions else float("nan")
    return (
        f"{len(runs)} logs | median fraction {median:.3f} over the {len(fractions)} where perfect saves >= 0.1 % | "
        f"mean saving {statistics.mean(saving):.3f} % | {len(bad)} above constant + 0.1 %, worst {min(saving):.2f} %, "
        f"sum of their losses {sum(bad):.2f} points"
    )


def describe(name, values):
    sd = statistics.stdev(values) if len(values) > 1 else float("nan")
    sem = sd / len(values) ** 0.5
    return (
        f"{name:<22} mean {statistics.mean(values):+.3f} sd {sd:.3f} sem {sem:.3f} "
        f"min {min(values):+.3f} max {max(values):+.3f}"
    )


def main(argv):
    if "--" not in argv:
        if not argv:
            sys.exit(__doc__)
        print("pooled:", pooled([load(d) for d in argv]))
        return
    split = argv.index("--")
    if len(argv) != 2 * split + 1 or not split:
        sys.exit("give as many NEW_DIRs after -- as BASE_DIRs before it")
    base = [load(d) for d in argv[:split]]
    new = [load(d) for d in argv[split + 1 :]]
    change = {m: [] for m in MODES}
    saving = []
    for b_runs, n_runs in zip(base, new):
        for log in sorted(b_runs.keys() & n_runs.keys()):
            (b, _), (n, _) = b_runs[log], n_runs[log]
            for mode in MODES:
                change[mode].append(100 * (n[mode]["fuel_kg"] / b[mode]["fuel_kg"] - 1))
            saving.append(
                100 * (n["predictor"]["fuel_saving_vs_constant"] - b["predictor"]["fuel_saving_vs_constant"])
            )
    print(f"{len(saving)} logs paired")
    for mode in MODES:
        print(describe(f"{mode} fuel [%]", change[mode]))
    print(describe("saving [points]", saving))
    print("base:", pooled(base))
    print("new: ", pooled(new))


if __name__ == "__main__":
    main(sys.argv[1:])
