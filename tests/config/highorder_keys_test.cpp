// The high-order scenario tables: the preset, defaults of absent tables, the resolved dump, the key list, and errors
// that name the key for bad input.

#include <gtest/gtest.h>

#include <string>

#include "aorl/config/scenario.hpp"
#include "aorl/core/error.hpp"

namespace {

using aorl::config::load_scenario;
using aorl::config::parse_scenario;

std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scenario(text, "test.toml", ".", overrides);
  } catch (const aorl::Error& e) {
    return e.what();
  }
  return "";
}

TEST(HighOrderKeys, PresetHasEveryTable) {
  const auto s = load_scenario("highorder");
  ASSERT_TRUE(s.telescope && s.atmosphere && s.dm && s.wfs && s.science);
  EXPECT_EQ(s.telescope->pupil_samples, 64);
  EXPECT_EQ(s.wfs->sensor.lenslets, 16);
  EXPECT_EQ(s.dm->actuators_across, 17);
  EXPECT_EQ(s.loop.lag_frames, 2);
  ASSERT_EQ(s.atmosphere->layer.size(), 1u);
  EXPECT_DOUBLE_EQ(s.atmosphere->layer[0].velocity_mps, 10.0);
  const auto large = load_scenario("highorder-large");
  EXPECT_EQ(large.wfs->sensor.lenslets, 24);
  EXPECT_EQ(large.dm->actuators_across, 25);
  // A tip/tilt preset has none of them.
  EXPECT_FALSE(load_scenario("vibrations").telescope.has_value());
}

TEST(HighOrderKeys, AbsentTablesTakeDefaultsAndTheDumpRoundTrips) {
  const auto s = parse_scenario("[telescope]\npupil_samples = 64\n[[atmosphere.layer]]\ncn2_weight = 0.7\n"
                                "[[atmosphere.layer]]\ncn2_weight = 0.3\nvelocity_mps = 20.0\ndirection_deg = 90.0\n",
                                "test.toml", ".");
  ASSERT_TRUE(s.dm && s.wfs && s.science);
  EXPECT_EQ(s.dm->actuators_across, 17);
  ASSERT_EQ(s.atmosphere->layer.size(), 2u);
  EXPECT_DOUBLE_EQ(s.atmosphere->layer[1].velocity_mps, 20.0);
  const auto again = parse_scenario(aorl::config::to_toml(s), "dump.toml", ".");
  ASSERT_TRUE(again.telescope && again.science);
  EXPECT_EQ(again.atmosphere->layer.size(), 2u);
  EXPECT_DOUBLE_EQ(again.atmosphere->layer[1].direction_deg, 90.0);
  EXPECT_EQ(again.wfs->sensor.lenslets, s.wfs->sensor.lenslets);
  // Overrides reach the new tables.
  const auto set = load_scenario("highorder", {"wfs.photons_per_frame=1e6", "atmosphere.layer.0.velocity_mps=5"});
  EXPECT_DOUBLE_EQ(set.wfs->sensor.photons_per_frame, 1e6);
  EXPECT_DOUBLE_EQ(set.atmosphere->layer[0].velocity_mps, 5.0);
  // The key list documents them.
  const std::string keys = aorl::config::describe_keys();
  for (const char* key : {"telescope (optional table).pupil_samples", "atmosphere (optional table).r0_m",
                          "layer[i] (array of tables).velocity_mps", "dm (optional table).stroke_limit_um",
                          "wfs (optional table).lenslets", "science (optional table).every_frames"}) {
    EXPECT_NE(keys.find(key), std::string::npos) << key;
  }
}

TEST(HighOrderKeys, BadInputNamesTheKey) {
  EXPECT_NE(error_of("[telescope]\npupil_samples = 64\n[wfs]\nlenslets = 12\n").find("wfs.lenslets"),
            std::string::npos);
  EXPECT_NE(error_of("[telescope]\n[atmosphere]\nr0_m = 0.0\n").find("atmosphere.r0_m"), std::string::npos);
  EXPECT_NE(error_of("[telescope]\n[atmosphere]\nr0_m = -0.1\n").find("atmosphere.r0_m"), std::string::npos);
  // 0.125 m pixels at 1 kHz: at most 125 m/s.
  EXPECT_NE(error_of("[telescope]\n[[atmosphere.layer]]\nvelocity_mps = 200.0\n").find(
                "atmosphere.layer.0.velocity_mps"),
            std::string::npos);
  EXPECT_EQ(error_of("[telescope]\n[[atmosphere.layer]]\nvelocity_mps = 100.0\n"), "");
  EXPECT_NE(error_of("[dm]\nactuators_across = 17\n").find("[telescope]"), std::string::npos);
  EXPECT_NE(error_of("[telescope]\n[dm]\nactuator_count = 3\n").find("dm.actuator_count"), std::string::npos);
  EXPECT_NE(error_of("[telescope]\n[[atmosphere.layer]]\ncn2_weight = 0.0\n").find("cn2_weight"), std::string::npos);
  // The same check through --set names the override.
  const std::string set = error_of("[telescope]\n", {"wfs.lenslets=7"});
  EXPECT_NE(set.find("wfs.lenslets"), std::string::npos) << set;
}

}  // namespace
