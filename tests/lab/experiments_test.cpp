// The lab experiments' pieces: the sweep's scenarios and frequencies.

#include "aorl/lab/experiments.hpp"

#include <algorithm>

#include <gtest/gtest.h>

#include "aorl/core/error.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::lab {
namespace {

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
