#!/usr/bin/env bash
# The defaults on scenarios no default was tuned on (benchmarks/scenarios/suite-*.toml): `aorl train` with no flag
# but a wall budget, then the final and the kept policy over 10 s (seed 1, disjoint from the training's validation
# seeds) beside the optimal integrator, and the bound (`aorl bound`). Prints one table (benchmarks/RESULTS.md,
# "The defaults on unseen scenarios").
#   benchmarks/scripts/defaults-suite.sh [SCENARIO.toml ...]     (default: every suite scenario)
# AORL (default build/aorl) is the binary, BUDGET (default 600) the training's wall budget in s, OUT (default
# runs/suite) the folder.
set -euo pipefail
aorl=${AORL:-build/aorl}
budget=${BUDGET:-600}
out=${OUT:-runs/suite}
export OPENBLAS_NUM_THREADS=1
mkdir -p "$out"
scenarios=("$@")
[ ${#scenarios[@]} -gt 0 ] || scenarios=(benchmarks/scenarios/suite-*.toml)
number() { sed -n "s/.*\"$2\": *\([-0-9.e+]*\).*/\1/p" "$1" | head -n 1; }
rows=()
for scenario in "${scenarios[@]}"; do
  name=$(basename "$scenario" .toml)
  run=$out/$name
  rm -rf "$run"
  start=$(date +%s)
  "$aorl" train --scenario "$scenario" --time-budget "$budget" --no-report --out "$run" > "$run.train.log" 2>&1
  wall=$(( $(date +%s) - start ))
  "$aorl" evaluate --scenario "$scenario" --policy "$run/policy" --seconds 10 --seed 1 --no-report \
    --out "$run/eval10" > "$run.eval.log" 2>&1
  "$aorl" evaluate --scenario "$scenario" --policy "$run/policy_best" --seconds 10 --seed 1 --no-report \
    --out "$run/eval10-kept" > "$run.eval-kept.log" 2>&1
  "$aorl" bound --scenario "$scenario" --out "$run/bound" > "$run.bound.log" 2>&1 || true
  integ=$(number "$run/eval10/summary.json" rms_integrator)
  final=$(number "$run/eval10/summary.json" rms_rl)
  kept=$(number "$run/eval10-kept/summary.json" rms_rl)
  bound=$(number "$run/bound/summary.json" bound_rms)
  row=$(python3 - "$name" "$integ" "$final" "$kept" "${bound:-nan}" "$wall" <<'PY'
import sys
name, integ, final, kept, bound, wall = sys.argv[1], *map(float, sys.argv[2:6]), sys.argv[6]
def cell(rms):
    if rms != rms: return "-"
    if rms == 0: return "0 (lines are predictable from an infinite past)"
    ratio = integ / rms
    return f"{rms:.4f} ({ratio:.2f}x, {100 * (1 - rms / integ):.1f} % lower)"
print(f"| {name} | {integ:.4f} | {cell(final)} | {cell(kept)} | {cell(bound)} | {wall} |")
PY
)
  echo "$row"
  rows+=("$row")
done
echo
echo "| scenario | optimal integrator (lambda/D, 10 s) | final policy | kept policy | bound | training wall s |"
echo "| --- | --- | --- | --- | --- | --- |"
printf '%s\n' "${rows[@]}"
