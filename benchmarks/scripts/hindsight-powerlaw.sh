#!/usr/bin/env bash
# The linear hindsight policy on the powerlaw preset (benchmarks/RESULTS.md, "A skip path, past observations and
# hindsight least squares"): trains runs/NAME, then evaluates it over 10 s and 60 s (seed 1).
#   benchmarks/scripts/hindsight-powerlaw.sh NAME EPISODES [more aorl train options]
# AORL (default build/aorl) is the binary, EPISODE_LENGTH (default 10000) the training episodes' frames, SEED
# (default 1) the training seed (the evaluations use seed 1).
set -euo pipefail
name=$1 episodes=$2
shift 2
aorl=${AORL:-build/aorl}
out=runs/$name
mkdir -p runs
"$aorl" train --scenario powerlaw --set loop.stroke_limit_rad=10 --set loop.episode_length="${EPISODE_LENGTH:-10000}" \
  --episodes "$episodes" --rdpg eval_every=2 --rdpg eval_episodes=2 --rdpg sigma0_rad=0.01 --rdpg actor_skip=true \
  --rdpg skip_fit=true --rdpg skip_fit_target=hindsight --rdpg hindsight_frames=3 --rdpg skip_only=true \
  --rdpg dagger=true --rdpg pretrain_steps=0 --rdpg train_steps_per_episode=0 --rdpg command_integral=true \
  --rdpg command_history=23 --rdpg observation_history=20 \
  --rdpg 'input_memory=[10,20,30,50,70,100,150,200,300,500,700,1000]' --rdpg replay_capacity=10 \
  --seed "${SEED:-1}" --out "$out" "$@" > "$out.train.log" 2>&1
for seconds in 10 60; do
  "$aorl" evaluate --scenario powerlaw --policy "$out/policy" --seconds $seconds --seed 1 --out "$out/eval$seconds" \
    > "$out.eval$seconds.log" 2>&1
  grep -h '"rms_rl"\|"rms_integrator"\|"ratio"' "$out/eval$seconds/summary.json" | tr -d ' \n'
  echo
done
