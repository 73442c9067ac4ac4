// One closed-loop environment step with the optics in the loop: apply the command (lag queue), the summed
// disturbance of the preset, tilt + propagation + centre of gravity, reward. Compare with hcipy's 0.26 ms (N=64, q=2,
// na=8) to 0.62 ms (q=4, na=16) for tilt + propagate + COG alone (tests/data/hcipy/timing_openblas_1thread.csv).

#include <benchmark/benchmark.h>

#include <string>

#include "aorl/config/scenario.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace {

void BM_EnvironmentStep(benchmark::State& state, const std::string& preset) {
  const aorl::config::Scenario scenario = aorl::config::load_scenario(
      preset, {"optics.pupil_samples=" + std::to_string(state.range(0)),
               "optics.focal_q=" + std::to_string(state.range(1)),
               "optics.focal_num_airy=" + std::to_string(state.range(2)) + ".0", "loop.episode_length=65536"});
  aorl::loop::TipTiltEnvironment env(scenario);
  env.reset(1);
  Eigen::VectorXd action = Eigen::VectorXd::Constant(2, 0.01);
  for (auto _ : state) {
    const aorl::loop::Step& step = env.step(action);
    benchmark::DoNotOptimize(step.observation.data());
    action = -0.3 * step.observation;
    if (step.done) {
      state.PauseTiming();
      env.reset(2);
      state.ResumeTiming();
    }
  }
}

void configurations(benchmark::internal::Benchmark* b) {
  b->Args({64, 2, 8})->Args({64, 2, 16})->Args({64, 4, 16})->Args({128, 3, 12})->Args({256, 4, 16});
  b->Unit(benchmark::kMicrosecond);
}

BENCHMARK_CAPTURE(BM_EnvironmentStep, vibrations, std::string("vibrations"))->Apply(configurations);
BENCHMARK_CAPTURE(BM_EnvironmentStep, powerlaw, std::string("powerlaw"))->Apply(configurations);

}  // namespace

BENCHMARK_MAIN();
