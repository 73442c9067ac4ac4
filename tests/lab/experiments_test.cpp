// The lab experiments' pieces: the gain search on any environment, the sweep's scenarios and frequencies.

#include "aorl/lab/experiments.hpp"

#include <algorithm>

#include <gtest/gtest.h>

#include "aorl/core/error.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::lab {
namespace {

TEST(Experiments, GainSearchOnAnEnvironmentFindsTheSimulatorsOptimum) {
  // On the simulator itself (linear sensor, no noise: observation = residual) both searches minimise the same RMS.
  config::Scenario s = config::load_scenario("vibrations", {"sensor.model=\"linear\""});
  const control::GainSearch reference = control::tune_integrator(s, 0.5, 3);
  s.loop.episode_length = 500;
  loop::TipTiltEnvironment env(s);
  std::vector<std::size_t> run_numbers, run_counts;
  std::vector<double> reported;
  const auto on_run = [&](std::size_t run, std::size_t runs, double gain, double rms) {
    run_numbers.push_back(run);
    run_counts.push_back(runs);
    reported.push_back(gain + rms);
  };
  const control::GainSearch search = tune_integrator_on(env, 500, 3, {}, on_run, 0.6);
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

TEST(Experiments, GainSearchGoesOnFromTheRunsOfAnInterruptedOne) {
  config::Scenario s = config::load_scenario("vibrations", {"sensor.model=\"linear\""});
  s.loop.episode_length = 300;
  loop::TipTiltEnvironment env(s);
  // The full search, its runs in the order they were made.
  control::GainSearch made;
  const auto record = [&made](std::size_t, std::size_t, double gain, double rms) {
    made.gains.push_back(gain);
    made.rms_values.push_back(rms);
  };
  const control::GainSearch full = tune_integrator_on(env, 300, 3, {}, record, 0.6);
  ASSERT_EQ(made.gains.size(), full.gains.size());
  // Interrupted after 5 runs, with their RMS marked (doubled) so that the result shows they were reused, not re-run.
  control::GainSearch done;
  for (std::size_t k = 0; k < 5; ++k) {
    done.gains.push_back(made.gains[k]);
    done.rms_values.push_back(2.0 * made.rms_values[k]);
  }
  std::vector<std::size_t> numbers;
  const auto on_run = [&numbers](std::size_t run, std::size_t, double, double) { numbers.push_back(run); };
  const control::GainSearch resumed = tune_integrator_on(env, 300, 3, done, on_run, 0.6);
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

TEST(Experiments, SweepScenarioHasOneVibrationOrNone) {
  const config::Scenario base = config::load_scenario("lab-varying-vibration");
  const config::Scenario at = sweep_scenario(base, 1.25, 0.1, 2000);
  ASSERT_EQ(at.disturbance.vibration.size(), 1u);
  EXPECT_FALSE(at.disturbance.varying_vibration.has_value());
  EXPECT_EQ(at.disturbance.vibration[0].axis, 0);
  EXPECT_EQ(at.disturbance.vibration[0].frequency_hz, 1.25);
  EXPECT_EQ(at.disturbance.vibration[0].amplitude, 0.1);
  EXPECT_EQ(at.loop.episode_length, 2000);
  EXPECT_EQ(at.reward.scale, base.reward.scale);
  // 0 Hz: the bench's noise alone, as in the paper.
  EXPECT_TRUE(sweep_scenario(base, 0.0, 0.1, 2000).disturbance.vibration.empty());
  // The point's scenario is a valid scenario file.
  const config::Scenario again = config::parse_scenario(config::to_toml(at), "sweep.toml", ".");
  EXPECT_EQ(again.disturbance.vibration.size(), 1u);
}

TEST(Experiments, FrequencyListsAndRanges) {
  const std::vector<double> paper = parse_frequencies("0:1.8:0.1");
  ASSERT_EQ(paper.size(), 19u);
  EXPECT_EQ(paper.front(), 0.0);
  EXPECT_DOUBLE_EQ(paper[3], 0.3);
  EXPECT_DOUBLE_EQ(paper.back(), 1.8);
  EXPECT_EQ(parse_frequencies("0.5,1.25"), (std::vector<double>{0.5, 1.25}));
  for (const char* bad : {"1:0:0.1", "0:1:0", "0:1", "a,b", "-1", ""}) {
    EXPECT_THROW(parse_frequencies(bad), Error) << bad;
  }
}

}  // namespace
}  // namespace aorl::lab
