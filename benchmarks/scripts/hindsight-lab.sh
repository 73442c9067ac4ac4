#!/usr/bin/env bash
# The linear hindsight policy on a lab preset, trained through the streams on the emulated bench (started here in
# lockstep), then run there for 2500 frames beside the integrator (benchmarks/RESULTS.md, "Hindsight least squares on
# the lab presets"; the target of the bench's 2-3 frame delay, "The bound under the bench's delay").
#   benchmarks/scripts/hindsight-lab.sh SCENARIO NAME [more aorl train options]
# The earlier lag-3 target: add --rdpg hindsight_frames=3 --rdpg hindsight_jitter_frames=0 --rdpg hindsight_next_weight=0.5
# SCENARIO: lab-vibrations (20 past observations, the gain searched on the bench) or lab-powerlaw (10, g = 0.41).
# AORL (default build/aorl) is the binary, SEED (default 1) the training seed.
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
"$aorl" train --scenario "$scenario" --bench $prefix --episodes 200 --seed "${SEED:-1}" --tune-seconds 27.8 \
  --no-report --rdpg eval_every=10 --rdpg eval_episodes=4 --rdpg sigma0_rad=0.002 --rdpg actor_skip=true \
  --rdpg skip_fit=true --rdpg skip_fit_target=hindsight --rdpg hindsight_frames=2 --rdpg hindsight_jitter_frames=1 \
  --rdpg skip_only=true --rdpg dagger=true --rdpg pretrain_steps=0 --rdpg train_steps_per_episode=0 \
  --rdpg command_integral=true --rdpg command_history=$((history + 3)) --rdpg observation_history=$history \
  --rdpg 'input_memory=[5,10,20,50,100]' --rdpg replay_capacity=100 --rdpg integrator_episodes=10 \
  --rdpg warmup_episodes=10 --out "$out" "$@" > "$out.train.log" 2>&1
"$aorl" evaluate --scenario "$scenario" --bench $prefix --policy "$out/policy" --seconds 138.9 "${gain[@]}" \
  --out "$out/bench-eval" > "$out.eval.log" 2>&1
grep -h '"rms_rl"\|"rms_integrator"\|"ratio"' "$out/bench-eval/summary.json" | tr -d ' \n'
echo
