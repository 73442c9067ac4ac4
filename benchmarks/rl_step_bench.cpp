// One RDPG training step at the paper's sizes (N = 64 windows of l = 50 frames, LSTM 64, FC 64), on a replay buffer
// filled from the toy environment, for each way of obtaining the LSTM state at a window's start; plus its parts and
// one acting step.
//
//   ./build-rl/rl_step_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include "aorl/rl/rdpg.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/toy_environment.hpp"

namespace {

using aorl::rl::InitialState;

aorl::rl::ToyEnvironmentParams paper_like_environment() {
  aorl::rl::ToyEnvironmentParams p;
  p.axes = 2;
  p.lag_frames = 3;
  p.episode_length = 500;
  p.vibrations = {{0, 13.0, 0.5}, {0, 37.0, 0.25}, {0, 91.0, 0.125},
                  {1, 11.0, 0.5}, {1, 43.0, 0.25}, {1, 87.0, 0.125}};
  return p;
}

// A learner at the paper's sizes whose buffer holds 10 episodes of the current (untrained) policy.
struct Fixture {
  explicit Fixture(InitialState mode) : env(paper_like_environment()), learner(config(mode), env) {
    for (int k = 0; k < 10; ++k) {
      learner.replay.add(learner.collect(static_cast<std::uint64_t>(k), 0.3, k % 2 == 0).episode);
    }
  }
  static aorl::rl::RdpgConfig config(InitialState mode) {
    auto c = aorl::rl::RdpgConfig::paper();
    c.initial_state = mode;
    return c;
  }
  aorl::rl::ToyEnvironment env;
  aorl::rl::Rdpg learner;
};

void BM_TrainStep(benchmark::State& state) {
  Fixture f(static_cast<InitialState>(state.range(0)));
  for (auto _ : state) {
    auto stats = f.learner.update(f.learner.sample());
    benchmark::DoNotOptimize(stats);
  }
  state.SetLabel(aorl::rl::to_string(static_cast<InitialState>(state.range(0))));
}
BENCHMARK(BM_TrainStep)
    ->Arg(static_cast<int>(InitialState::kZero))
    ->Arg(static_cast<int>(InitialState::kStored))
    ->Arg(static_cast<int>(InitialState::kBurnIn))
    ->Unit(benchmark::kMillisecond)
    ->MinTime(3.0);

// The parts of a burn-in step: sampling the batch, the losses (forward passes) and the whole update.
void BM_Sample(benchmark::State& state) {
  Fixture f(InitialState::kBurnIn);
  for (auto _ : state) benchmark::DoNotOptimize(f.learner.sample());
}
BENCHMARK(BM_Sample)->Unit(benchmark::kMillisecond);

// Sampling from long episodes with long-memory inputs (the power-law imitation runs: 5000-frame episodes, command
// integral, averages over 10, 100 and 1000 frames, 100 frames of burn-in), 10 episodes in the buffer.
void BM_SampleLongEpisodesMemory(benchmark::State& state) {
  auto params = paper_like_environment();
  params.episode_length = 5000;
  aorl::rl::ToyEnvironment env(params);
  auto c = aorl::rl::RdpgConfig::paper();
  c.command_integral = true;
  c.input_memory = {10, 100, 1000};
  c.burn_in = 100;
  aorl::rl::Rdpg learner(c, env);
  for (int k = 0; k < 10; ++k) learner.replay.add(learner.collect(static_cast<std::uint64_t>(k), 0.3, true).episode);
  for (auto _ : state) benchmark::DoNotOptimize(learner.sample());
}
BENCHMARK(BM_SampleLongEpisodesMemory)->Unit(benchmark::kMillisecond);

void BM_WindowStatesBurnIn(benchmark::State& state) {
  Fixture f(InitialState::kBurnIn);
  auto batch = f.learner.sample();
  for (auto _ : state) benchmark::DoNotOptimize(f.learner.window_states(batch));
}
BENCHMARK(BM_WindowStatesBurnIn)->Unit(benchmark::kMillisecond);

void BM_LossesForward(benchmark::State& state) {
  Fixture f(InitialState::kZero);
  auto batch = f.learner.sample();
  for (auto _ : state) benchmark::DoNotOptimize(f.learner.losses(batch));
}
BENCHMARK(BM_LossesForward)->Unit(benchmark::kMillisecond);

// One acting step of the policy (batch 1, state kept), as in collection and evaluation.
void BM_PolicyAct(benchmark::State& state) {
  Fixture f(InitialState::kZero);
  aorl::rl::RlPolicy policy(f.learner.actor);
  Eigen::VectorXd o = Eigen::VectorXd::Constant(2, 0.1), prev = Eigen::VectorXd::Zero(2), a(2);
  for (auto _ : state) {
    policy.act(o, prev, a);
    benchmark::DoNotOptimize(a.data());
  }
}
BENCHMARK(BM_PolicyAct)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
