// The baselines on the `highorder` preset: the modal integrator with one gain, with per-mode gains fitted on the
// pseudo-open loop, and the per-mode linear predictive controller, each run for `frames` frames of closed loop on the
// same turbulence (seed 100), with their residual wavefront (nm), Strehl at 1.6 um and raw contrast at 2, 3, 5 and 8
// lambda/D as counters. Not a timing: each runs once (the time column is the whole run). The gains and predictors
// are fitted on a record of the single-gain integrator on another seed (7).

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>

#include "aorl/config/scenario.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/modal.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace {

constexpr double kThreshold = 0.05;   // modal filtering: singular values below 5 % of the largest are dropped
constexpr double kGain = 0.3;         // the single-gain integrator
constexpr double kLeak = 0.01;        // bleeds off the modes the valid lenslets barely see
constexpr double kMaxModalGain = 0.5; // per-mode gains capped: the scalar fit ignores the modes' coupling
constexpr double kRidge = 1e-2;       // the predictors' ridge; at 1e-6 they extrapolate and the loop diverges
constexpr int kHistory = 4;           // past values per predictor
constexpr std::size_t kFit = 4000;    // frames of pseudo-open loop for the fits
constexpr std::size_t kFrames = 5000; // frames evaluated (5 s at 1 kHz), after 200 frames of convergence

std::unique_ptr<aorl::control::Controller> make(const std::string& which, aorl::loop::HighOrderEnvironment& env) {
  const aorl::control::ModalBasis basis(env.interaction_matrix(), kThreshold);
  auto integrator = std::make_unique<aorl::control::ModalIntegrator>(basis, Eigen::VectorXd::Constant(1, kGain),
                                                                      kLeak);
  if (which == "none") return std::make_unique<aorl::control::OpenLoop>();
  if (which == "integrator") return integrator;
  const Eigen::MatrixXd pol = aorl::control::record_pseudo_open_loop(env, *integrator, basis, 7, kFit);
  const int lag = env.scenario().loop.lag_frames;
  if (which == "modal-gains") {
    return std::make_unique<aorl::control::ModalIntegrator>(
        basis, aorl::control::optimal_modal_gains(pol, lag, kMaxModalGain), kLeak);
  }
  return std::make_unique<aorl::control::ModalPredictiveController>(
      basis, aorl::control::fit_modal_predictors(pol, lag, kHistory, kRidge), lag);
}

void BM_Baseline(benchmark::State& state, std::string which) {
  const auto scenario = aorl::config::load_scenario("highorder", {"loop.episode_length=100000",
                                                                  "science.every_frames=5"});
  aorl::loop::HighOrderEnvironment env(scenario);
  auto controller = make(which, env);
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(env.action_size()), action(env.action_size());
  Eigen::VectorXd curve(env.camera().separations_lambda_d().size());
  double sum2 = 0.0, strehl = 0.0;
  std::size_t strehl_frames = 0;
  for (auto _ : state) {
    env.reset(100);
    controller->reset();
    previous.setZero();
    for (std::size_t k = 0; k < 200 + kFrames; ++k) {
      if (k == 200) env.clear_long_exposure();
      controller->act(env.current().observation, previous, action);
      previous = env.step(action).applied;
      if (k >= 200) {
        sum2 += env.residual_rms_nm() * env.residual_rms_nm();
        if (env.frame() % 5 == 0) {
          strehl += env.strehl();
          ++strehl_frames;
        }
      }
    }
  }
  env.contrast_curve(curve);
  state.counters["residual_nm"] = std::sqrt(sum2 / kFrames);
  state.counters["strehl"] = strehl / static_cast<double>(strehl_frames);
  for (int separation : {2, 3, 5, 8}) state.counters["c" + std::to_string(separation)] = curve[separation - 1];
}

BENCHMARK_CAPTURE(BM_Baseline, open_loop, std::string("none"))->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Baseline, integrator, std::string("integrator"))->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Baseline, modal_gains, std::string("modal-gains"))->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_Baseline, predictive, std::string("predictive"))->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
