#!/usr/bin/env bash
# The hindsight least-squares learner (aorl train's default, docs/hindsight-ls.md) on the powerlaw preset
# (benchmarks/RESULTS.md, "The default learner"): trains runs/NAME, then evaluates its final policy over 10 s and 60 s
# (seed 1).
#   benchmarks/scripts/hindsight-powerlaw.sh NAME [EPISODES] [more aorl train options, e.g. --ls ridge=1e-8]
# AORL (default build/aorl) is the binary, SEED (default 1) the training seed (the evaluations use seed 1).
# EPISODES defaults to hindsight_ls.episodes (20). The RDPG recipe this replaces (--rdpg skip_only=true and its keys,
# removed after commit 6a5801f) gave 30.1-30.4 % over 10 s and 31.2 % over 60 s for training seeds 1-3.
set -euo pipefail
name=$1
shift
episodes=()
if [ $# -gt 0 ] && [[ $1 =~ ^[0-9]+$ ]]; then
  episodes=(--ls "episodes=$1")
  shift
fi
aorl=${AORL:-build/aorl}
out=runs/$name
mkdir -p runs
"$aorl" train --scenario powerlaw "${episodes[@]}" --seed "${SEED:-1}" --no-report --out "$out" "$@" \
  > "$out.train.log" 2>&1
for seconds in 10 60; do
  "$aorl" evaluate --scenario powerlaw --policy "$out" --seconds $seconds --seed 1 --out "$out/eval$seconds" \
    > "$out.eval$seconds.log" 2>&1
  grep -h '"rms_rl"\|"rms_integrator"\|"ratio"' "$out/eval$seconds/summary.json" | tr -d ' \n'
  echo
done
