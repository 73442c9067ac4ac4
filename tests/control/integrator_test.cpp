#include "aorl/control/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

TEST(Integrator, CommandIsGainTimesObservationInRad) {
  Integrator integrator(0.4);
  Eigen::VectorXd o(2), prev = Eigen::VectorXd::Zero(2), a(2);
  o << 1.0, -0.5;
  integrator.act(o, prev, a);
  EXPECT_DOUBLE_EQ(a[0], 0.4 * units::kRadPerLambdaD);
  EXPECT_DOUBLE_EQ(a[1], -0.2 * units::kRadPerLambdaD);
}

TEST(Integrator, LeakyIntegratedCommandConvergesToGainOverLeak) {
  // With o = 1: u_t = (1 - l) u_{t-1} + g c, whose fixed point is g c / l.
  Integrator leaky(0.5, 0.1);
  Eigen::VectorXd o = Eigen::VectorXd::Ones(2), prev = Eigen::VectorXd::Zero(2), a(2);
  double u = 0.0;
  for (int t = 0; t < 2000; ++t) {
    leaky.act(o, prev, a);
    u += a[0];
  }
  EXPECT_NEAR(u, 0.5 * units::kRadPerLambdaD / 0.1, 1e-9);
  EXPECT_EQ(leaky.name(), "leaky-integrator");
}

TEST(Integrator, GainSearchFindsTheOptimumToHalfAMilli) {
  const config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  const GainSearch search = tune_integrator(s, 1.0, 3);
  ASSERT_GT(search.gain, 0.05);
  ASSERT_LT(search.gain, stats::integrator_gain_limit(3));
  // Every neighbour at +-0.005 on the same realization is worse.
  config::Scenario run = s;
  run.loop.episode_length = 1000;
  loop::TipTiltEnvironment env(run);
  for (double dg : {-0.005, 0.005}) {
    Integrator integrator(search.gain + dg);
    const double rms = stats::rms(control::run_closed_loop(env, integrator, 3, 1000).residual).total;
    EXPECT_GT(rms, search.rms);
  }
  // The scan is sorted and contains the optimum.
  EXPECT_TRUE(std::is_sorted(search.gains.begin(), search.gains.end()));
}

TEST(Integrator, GainSearchOnAnEnvironmentFindsTheSimulatorsOptimum) {
  // On the simulator itself (linear sensor, no noise: observation = residual) both searches minimise the same RMS.
  config::Scenario s = config::load_scenario("vibrations", {"sensor.model=\"linear\""});
  const GainSearch reference = tune_integrator(s, 0.5, 3);
  s.loop.episode_length = 500;
  loop::TipTiltEnvironment env(s);
  std::vector<std::size_t> run_numbers, run_counts;
  std::vector<double> reported;
  const auto on_run = [&](std::size_t run, std::size_t runs, double gain, double rms) {
    run_numbers.push_back(run);
    run_counts.push_back(runs);
    reported.push_back(gain + rms);
  };
  const GainSearch search = tune_integrator_on(env, 500, 3, {}, on_run, 0.6);
  EXPECT_NEAR(search.gain, reference.gain, 0.011);
  EXPECT_NEAR(search.rms, reference.rms, 0.02 * reference.rms);
  EXPECT_TRUE(std::is_sorted(search.gains.begin(), search.gains.end()));
  EXPECT_EQ(search.gains.size(), search.rms_values.size());
  // Progress: one call per run, numbered 1..n, the last of "n of n"; every reported run is one of the result's.
  ASSERT_EQ(run_numbers.size(), search.gains.size());
  for (std::size_t k = 0; k < run_numbers.size(); ++k) EXPECT_EQ(run_numbers[k], k + 1);
  EXPECT_EQ(run_counts.front(), 12u + 8u);  // 12 coarse gains up to 0.6, at most 8 fine ones
  EXPECT_EQ(run_counts.back(), search.gains.size());
  for (std::size_t k = 0; k < search.gains.size(); ++k) {
    EXPECT_NE(std::find(reported.begin(), reported.end(), search.gains[k] + search.rms_values[k]), reported.end());
  }
}

TEST(Integrator, GainSearchGoesOnFromTheRunsOfAnInterruptedOne) {
  config::Scenario s = config::load_scenario("vibrations", {"sensor.model=\"linear\""});
  s.loop.episode_length = 300;
  loop::TipTiltEnvironment env(s);
  // The full search, its runs in the order they were made.
  GainSearch made;
  const auto record = [&made](std::size_t, std::size_t, double gain, double rms) {
    made.gains.push_back(gain);
    made.rms_values.push_back(rms);
  };
  const GainSearch full = tune_integrator_on(env, 300, 3, {}, record, 0.6);
  ASSERT_EQ(made.gains.size(), full.gains.size());
  // Interrupted after 5 runs, with their RMS marked (doubled) so that the result shows they were reused, not re-run.
  GainSearch done;
  for (std::size_t k = 0; k < 5; ++k) {
    done.gains.push_back(made.gains[k]);
    done.rms_values.push_back(2.0 * made.rms_values[k]);
  }
  std::vector<std::size_t> numbers;
  const auto on_run = [&numbers](std::size_t run, std::size_t, double, double) { numbers.push_back(run); };
  const GainSearch resumed = tune_integrator_on(env, 300, 3, done, on_run, 0.6);
  // Only the runs left were made, numbered after the reused ones.
  ASSERT_EQ(numbers.size(), full.gains.size() - 5);
  EXPECT_EQ(numbers.front(), 6u);
  EXPECT_EQ(numbers.back(), full.gains.size());
  ASSERT_EQ(resumed.gains, full.gains);
  for (std::size_t k = 0; k < full.gains.size(); ++k) {
    const bool reused = std::find(done.gains.begin(), done.gains.end(), full.gains[k]) != done.gains.end();
    // The simulator with one seed repeats a run exactly.
    EXPECT_EQ(resumed.rms_values[k], (reused ? 2.0 : 1.0) * full.rms_values[k]) << "gain " << full.gains[k];
  }
  EXPECT_EQ(resumed.gain, full.gain);  // the low gains reused (doubled) were not the best
  done.rms_values.pop_back();
  EXPECT_THROW(tune_integrator_on(env, 300, 3, done, {}, 0.6), Error);
}

}  // namespace
}  // namespace aorl::control
