// The baselines on the `highorder` preset (control::ModalBaselines with its default options): the modal integrator
// with one gain, with per-mode gains fitted on the pseudo-open loop, and the per-mode linear predictive controller,
// each run for `frames` frames of closed loop on the same turbulence (seed 100), with their residual wavefront (nm),
// Strehl at 1.6 um and raw contrast at 2, 3, 5 and 8 lambda/D as counters. Not a timing: each runs once (the time
// column is the whole run). The gains and predictors are fitted on a record of the single-gain integrator on another
// seed (7). `aorl compare --scenario highorder --seconds 5.2 --seed 100 --id-seed 7 --set science.every_frames=5`
// runs the same.

#include <benchmark/benchmark.h>

#include <string>

#include "aorl/analysis/highorder_run.hpp"
#include "aorl/config/scenario.hpp"
#include "aorl/control/modal_baselines.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace {

constexpr std::size_t kSettle = 200;   // frames of convergence
constexpr std::size_t kFrames = 5000;  // frames evaluated (5 s at 1 kHz)

void BM_Baseline(benchmark::State& state, std::string which) {
  const auto scenario =
      aorl::config::load_scenario("highorder", {"loop.episode_length=100000", "science.every_frames=5"});
  aorl::loop::HighOrderEnvironment env(scenario);
  aorl::control::ModalBaselines baselines(env, {});
  auto controller = baselines.make(which);
  aorl::analysis::HighOrderRun run;
  for (auto _ : state) {
    run = aorl::analysis::run_highorder(env, *controller, baselines.basis(), 100, kSettle + kFrames, kSettle);
  }
  state.counters["residual_nm"] = run.residual_rms_nm;
  state.counters["strehl"] = run.strehl;
  for (int separation : {2, 3, 5, 8}) state.counters["c" + std::to_string(separation)] = run.contrast[separation - 1];
}

BENCHMARK_CAPTURE(BM_Baseline, open_loop, std::string("none"))->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Baseline, integrator, std::string("integrator"))->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Baseline, modal_gains, std::string("modal-gains"))->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Baseline, predictive, std::string("predictive"))->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
