#!/usr/bin/env bash
# The hindsight least-squares learner (aorl train's default, docs/hindsight-ls.md) on a lab preset, trained through
# the streams on the emulated bench (started here in lockstep) with the bench's 500-frame episodes and the target of
# its 2-3 frame delay (lag 2, jitter 1: "The bound under the bench's delay"), then run there for 2500 frames beside the
# integrator (benchmarks/RESULTS.md, "Hindsight least squares on the lab presets").
#   benchmarks/scripts/hindsight-lab.sh SCENARIO NAME [more aorl train options, e.g. --ls episodes=2]
# SCENARIO: lab-vibrations (20 past observations, the gain searched on the bench) or lab-powerlaw (10, g = 0.41).
# AORL (default build/aorl) is the binary, SEED (default 1) the training seed. The RDPG recipe this replaces
# (--rdpg skip_only=true and its keys, removed after commit 6a5801f) gave 4.76-4.78x (lab-vibrations) and 6.6-7.5 %
# (lab-powerlaw) for training seeds 1-3.
set -euo pipefail
scenario=$1 name=$2
shift 2
aorl=${AORL:-build/aorl}
out=runs/$name
if [ "$scenario" = lab-powerlaw ]; then history=10 gain=(--gain 0.41); else history=20 gain=(--tune-seconds 27.8); fi
mkdir -p runs
export MILK_SHM_DIR=${MILK_SHM_DIR:-$(mktemp -d)}
prefix=hs$$_
"$aorl" bench-emulator --scenario "$scenario" --prefix $prefix --lockstep > "$out.emulator.log" 2>&1 &
emulator=$!
trap 'kill $emulator 2>/dev/null || true' EXIT
sleep 1
"$aorl" train --scenario "$scenario" --bench $prefix --seed "${SEED:-1}" --tune-seconds 27.8 --no-report \
  --ls episodes=200 --ls episode_frames=500 --ls warmup_episodes=10 --ls replay_episodes=100 \
  --ls lag_frames=2 --ls lag_jitter_frames=1 --ls observation_history=$history --ls 'input_memory=[5,10,20,50,100]' \
  --ls validate_every=10 --ls validation_episodes=4 --out "$out" "$@" > "$out.train.log" 2>&1
"$aorl" evaluate --scenario "$scenario" --bench $prefix --policy "$out/policy" --seconds 138.9 "${gain[@]}" \
  --out "$out/bench-eval" > "$out.eval.log" 2>&1
grep -h '"rms_rl"\|"rms_integrator"\|"ratio"' "$out/bench-eval/summary.json" | tr -d ' \n'
echo
