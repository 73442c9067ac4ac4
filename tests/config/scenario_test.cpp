#include "aorl/config/scenario.hpp"

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "aorl/core/error.hpp"

namespace aorl::config {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scenario(text, "test.toml", ".", overrides);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Scenario, VibrationsPresetIsThePapers) {
  const Scenario s = load_scenario("vibrations");
  EXPECT_EQ(s.loop.rate_hz, 1000.0);
  EXPECT_EQ(s.loop.lag_frames, 3);
  EXPECT_EQ(s.loop.episode_length, 500);
  ASSERT_EQ(s.disturbance.vibration.size(), 6u);
  std::vector<double> x, y;
  for (const auto& v : s.disturbance.vibration) (v.axis == 0 ? x : y).push_back(v.frequency_hz);
  EXPECT_EQ(x, (std::vector<double>{13, 37, 91}));
  EXPECT_EQ(y, (std::vector<double>{11, 43, 87}));
  EXPECT_FALSE(s.disturbance.power_law.has_value());
  EXPECT_EQ(s.reward.scale, 4.0);
  EXPECT_EQ(s.optics.pupil_samples, 64);
}

TEST(Scenario, PowerLawAndVaryingPresets) {
  const Scenario p = load_scenario("powerlaw");
  ASSERT_TRUE(p.disturbance.power_law.has_value());
  EXPECT_NEAR(p.disturbance.power_law->index, -8.0 / 3.0, 1e-12);
  EXPECT_EQ(p.disturbance.power_law->f_min_hz, 2.0);
  const Scenario v = load_scenario("varying-vibration");
  EXPECT_EQ(v.loop.rate_hz, 18.0);
  ASSERT_TRUE(v.disturbance.varying_vibration.has_value());
  EXPECT_EQ(v.disturbance.varying_vibration->frequency_max_hz, 1.8);
  EXPECT_EQ(v.disturbance.varying_vibration->redraw_every, 500);
}

TEST(Scenario, KeysNotSetTakeDefaults) {
  const Scenario s = parse_scenario("[loop]\nlag_frames = 2\n", "t.toml", ".");
  EXPECT_EQ(s.loop.lag_frames, 2);
  EXPECT_EQ(s.loop.rate_hz, 1000.0);
  EXPECT_EQ(s.optics.focal_q, 2);
  EXPECT_TRUE(s.disturbance.vibration.empty());
}

TEST(Scenario, UnknownKeyIsAnErrorNamingIt) {
  EXPECT_THAT(error_of("[loop]\nlag_frame = 2\n"), HasSubstr("'loop.lag_frame'"));
  EXPECT_THAT(error_of("[[disturbance.vibration]]\naxis = \"x\"\nfrequncy_hz = 3.0\n"),
              HasSubstr("'disturbance.vibration.0.frequncy_hz'"));
  EXPECT_THAT(error_of("[optix]\n"), HasSubstr("'optix'"));
}

TEST(Scenario, WrongTypeAndRangeAreErrorsNamingKeyAndValue) {
  const std::string type = error_of("[loop]\nlag_frames = 2.5\n");
  EXPECT_THAT(type, HasSubstr("'loop.lag_frames'"));
  EXPECT_THAT(type, HasSubstr("integer"));
  EXPECT_THAT(type, HasSubstr("test.toml"));
  const std::string range = error_of("[loop]\nlag_frames = 0\n");
  EXPECT_THAT(range, HasSubstr("'loop.lag_frames' = 0"));
  EXPECT_THAT(error_of("[[disturbance.vibration]]\naxis = \"z\"\n"), HasSubstr("\"z\""));
  EXPECT_THAT(error_of("[sensor]\nnoise_rms = -1.0\n"), HasSubstr("'sensor.noise_rms' = -1"));
  EXPECT_THAT(error_of("[loop\n"), HasSubstr("test.toml:"));
}

TEST(Scenario, ValuesThatOnlyGiveMeaninglessNumbersAreOutOfRange) {
  // An amplitude of 1e300 lambda/D gave "RMS inf", a 1e300 noise or a 2-pixel pupil a meaningless RMS, exit 0.
  EXPECT_THAT(error_of("[[disturbance.vibration]]\naxis = \"x\"\namplitude = 1e300\n"),
              HasSubstr("'disturbance.vibration.0.amplitude' = 1e+300"));
  EXPECT_THAT(error_of("[sensor]\nnoise_rms = 1e300\n"), HasSubstr("'sensor.noise_rms' = 1e+300"));
  EXPECT_THAT(error_of("[optics]\npupil_samples = 2\n"), HasSubstr("'optics.pupil_samples' = 2"));
  EXPECT_THAT(error_of("[optics]\npupil_samples = 4096\n"), HasSubstr("'optics.pupil_samples' = 4096"));
  EXPECT_THAT(error_of("[disturbance.power_law]\nrms = 1e300\n"), HasSubstr("'disturbance.power_law.rms'"));
  EXPECT_THAT(error_of("[disturbance.varying_vibration]\namplitude_max = 1e300\n"),
              HasSubstr("'disturbance.varying_vibration.amplitude_max'"));
  EXPECT_THAT(error_of("[disturbance.varying_vibration]\namplitude_min = inf\n"),
              HasSubstr("'disturbance.varying_vibration.amplitude_min' = inf"));
  // The presets' values stay inside the ranges.
  for (const std::string& name : preset_names()) EXPECT_NO_THROW(load_scenario(name, {})) << name;
}

TEST(Scenario, SetOverridesAnyKey) {
  const Scenario s = load_scenario("vibrations", {"loop.lag_frames=2", "disturbance.vibration.0.amplitude=0.3",
                                                  "sensor.model=linear", "disturbance.power_law.rms=0.5"});
  EXPECT_EQ(s.loop.lag_frames, 2);
  EXPECT_EQ(s.disturbance.vibration[0].amplitude, 0.3);
  EXPECT_EQ(s.sensor.model, "linear");
  ASSERT_TRUE(s.disturbance.power_law.has_value());
  EXPECT_EQ(s.disturbance.power_law->rms, 0.5);
  EXPECT_EQ(s.disturbance.power_law->f_min_hz, 2.0);
  EXPECT_THAT(error_of("", {"loop.lagframes=2"}), HasSubstr("'loop.lagframes'"));
  EXPECT_THAT(error_of("", {"loop.lag_frames"}), HasSubstr("key=value"));
  // A bad value from the command line names the file, the key, the value and the --set that gave it.
  const std::string bad = error_of("", {"loop.rate_hz=500", "loop.lag_jitter_dwell_frames=0.5"});
  EXPECT_THAT(bad, HasSubstr("test.toml: key 'loop.lag_jitter_dwell_frames' = 0.5 is out of range"));
  EXPECT_THAT(bad, HasSubstr("(given by --set loop.lag_jitter_dwell_frames=0.5)"));
  EXPECT_THAT(error_of("[loop]\nlag_frames = 0\n", {"loop.rate_hz=500"}), Not(HasSubstr("--set")));
}

TEST(Scenario, ResolvedDumpRoundTrips) {
  const Scenario a = load_scenario("vibrations", {"disturbance.vibration.2.phase_rad=0.5", "loop.stroke_limit_rad=3"});
  const Scenario b = parse_scenario(to_toml(a), "dump.toml", ".");
  EXPECT_EQ(to_toml(a), to_toml(b));
  EXPECT_EQ(b.disturbance.vibration.size(), 6u);
  ASSERT_TRUE(b.disturbance.vibration[2].phase_rad.has_value());
  EXPECT_EQ(*b.disturbance.vibration[2].phase_rad, 0.5);
  EXPECT_EQ(b.loop.stroke_limit_rad, 3.0);
}

TEST(Scenario, ReplayPathIsRelativeToTheScenarioFile) {
  const auto dir = std::filesystem::temp_directory_path() / "aorl_scenario_test";
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir / "s.toml");
    f << "[disturbance.replay]\nfile = \"tt.csv\"\nscale = 2.0\n";
  }
  const Scenario s = load_scenario((dir / "s.toml").string());
  ASSERT_TRUE(s.disturbance.replay.has_value());
  EXPECT_EQ(s.disturbance.replay->file, dir / "tt.csv");
  EXPECT_EQ(s.disturbance.replay->scale, 2.0);
  EXPECT_THAT(error_of("[disturbance.replay]\nscale = 1.0\n"), HasSubstr("'disturbance.replay.file' is required"));
}

TEST(Scenario, UnknownPresetListsThePresets) {
  try {
    load_scenario("vibration");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("vibrations"));
    EXPECT_THAT(e.what(), HasSubstr("powerlaw"));
  }
}

TEST(Scenario, KeysAreDocumented) {
  const std::string keys = describe_keys();
  EXPECT_THAT(keys, HasSubstr("loop.lag_frames = 3"));
  EXPECT_THAT(keys, HasSubstr("reward.scale = 4"));
  EXPECT_THAT(keys, HasSubstr("disturbance.power_law (optional table).index"));
}

// docs/configuration.md's key lists (the tip/tilt keys, then the high-order ones) are describe_keys() as it is, ranges
// included: a key, default or range changed in the code and not in the guide fails here.
TEST(Scenario, TheGuidesKeyListIsTheCodes) {
  std::ifstream guide(std::string(AORL_SOURCE_DIR) + "/docs/configuration.md");
  ASSERT_TRUE(guide.good());
  std::string line, listed;
  bool inside = false;
  while (std::getline(guide, line)) {
    if (line.rfind("```", 0) == 0) {
      inside = !inside;
      continue;
    }
    if (inside) listed += line + "\n";
  }
  EXPECT_EQ(listed, describe_keys()) << "docs/configuration.md's key lists differ from `aorl scenario keys`";
}

}  // namespace
}  // namespace aorl::config
