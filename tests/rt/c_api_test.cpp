// The C interface: opening, errors, stepping like the C++ policy, NULL handling, and the embedding example.

#include "aorl/rt/aorl_rt.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "../support/command.hpp"
#include "aorl/rt/model.hpp"
#include "aorl/rt/policy.hpp"

namespace aorl::rt {
namespace {

using ::testing::HasSubstr;

std::filesystem::path temp_file(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "aorl_rt_c_api_test";
  std::filesystem::create_directories(dir);
  return dir / name;
}

void write_bytes(const std::filesystem::path& file, const std::vector<std::uint8_t>& bytes, std::size_t n) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(n));
}

TEST(RtCApi, OpenStepMatchesTheCppPolicy) {
  Model m = random_model(2, 2, 32, 16, Gate::kHardSigmoidTorch, 0.9f, 12);
  m.description = "c api test";
  const auto file = temp_file("good.aorlrt");
  save(m, file);
  char error[256] = "unchanged";
  aorl_rt_policy* p = aorl_rt_open(file.c_str(), nullptr, error, sizeof(error));
  ASSERT_NE(p, nullptr) << error;
  EXPECT_STREQ(error, "");
  EXPECT_EQ(aorl_rt_observation_size(p), 2);
  EXPECT_EQ(aorl_rt_action_size(p), 2);
  EXPECT_EQ(aorl_rt_lstm_size(p), 32);
  EXPECT_EQ(aorl_rt_hidden_size(p), 16);
  EXPECT_EQ(aorl_rt_command_history(p), 1);
  EXPECT_FLOAT_EQ(aorl_rt_command_limit(p, 1), 0.9f);
  EXPECT_EQ(aorl_rt_command_limit(p, 2), 0.0f);
  EXPECT_STREQ(aorl_rt_description(p), "c api test");
  EXPECT_THAT(aorl_rt_instruction_set(), HasSubstr("time"));

  Policy cpp(m);
  float obs[2], prev[2] = {0.0f, 0.0f}, a[2], b[2];
  for (int t = 0; t < 200; ++t) {
    obs[0] = std::sin(0.05f * static_cast<float>(t));
    obs[1] = std::cos(0.03f * static_cast<float>(t));
    EXPECT_EQ(aorl_rt_step(p, obs, prev, a), AORL_RT_OK);
    cpp.step(obs, prev, b);
    EXPECT_EQ(a[0], b[0]);
    EXPECT_EQ(a[1], b[1]);
    prev[0] = a[0];
    prev[1] = a[1];
  }
  obs[1] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(aorl_rt_step(p, obs, prev, a), AORL_RT_NONFINITE_INPUT);
  EXPECT_EQ(a[0], prev[0]);  // hold_last by default
  aorl_rt_counters c;
  aorl_rt_get_counters(p, &c);
  EXPECT_EQ(c.steps, 201u);
  EXPECT_EQ(c.nonfinite_inputs, 1u);
  EXPECT_EQ(c.consecutive_fallbacks, 1u);
  aorl_rt_reset_counters(p);
  aorl_rt_get_counters(p, &c);
  EXPECT_EQ(c.steps, 0u);
  aorl_rt_reset(p);
  aorl_rt_close(p);
}

TEST(RtCApi, OptionsReachThePolicy) {
  const auto bytes = encode(random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3));
  aorl_rt_options o;
  aorl_rt_default_options(&o);
  EXPECT_EQ(o.fallback, AORL_RT_FALLBACK_HOLD_LAST);
  EXPECT_FLOAT_EQ(o.command_per_observation, 1.5707963f);
  o.fallback = AORL_RT_FALLBACK_INTEGRATOR;
  o.integrator_gain = 0.5f;
  o.command_per_observation = 2.0f;
  o.command_limit = 0.6f;
  aorl_rt_policy* p = aorl_rt_open_memory(bytes.data(), bytes.size(), &o, nullptr, 0);
  ASSERT_NE(p, nullptr);
  EXPECT_FLOAT_EQ(aorl_rt_command_limit(p, 0), 0.6f);
  const float obs[2] = {0.2f, std::numeric_limits<float>::infinity()}, prev[2] = {0.0f, 0.0f};
  float cmd[2];
  EXPECT_EQ(aorl_rt_step(p, obs, prev, cmd), AORL_RT_NONFINITE_INPUT);
  EXPECT_FLOAT_EQ(cmd[0], 0.5f * 2.0f * 0.2f);
  EXPECT_EQ(cmd[1], 0.0f);
  aorl_rt_close(p);

  // The supervisor's options and counters.
  aorl_rt_default_options(&o);
  EXPECT_EQ(o.supervise_limit, 0.0f);
  EXPECT_EQ(o.supervise_frames, 10u);
  o.supervise_limit = 0.1f;
  o.integrator_gain = 0.5f;
  p = aorl_rt_open_memory(bytes.data(), bytes.size(), &o, nullptr, 0);
  ASSERT_NE(p, nullptr);
  const float far[2] = {0.3f, 0.0f};
  EXPECT_EQ(aorl_rt_step(p, far, prev, cmd), AORL_RT_SUPERVISED);
  EXPECT_FLOAT_EQ(cmd[0], 0.5f * o.command_per_observation * 0.3f);
  aorl_rt_counters counters;
  aorl_rt_get_counters(p, &counters);
  EXPECT_EQ(counters.supervised, 1u);
  EXPECT_EQ(counters.takeovers, 1u);
  aorl_rt_close(p);

  o.fallback = 9;
  char error[256];
  EXPECT_EQ(aorl_rt_open_memory(bytes.data(), bytes.size(), &o, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr("fallback = 9"));
}

TEST(RtCApi, BadFilesGiveAMessageNotACrash) {
  const auto bytes = encode(random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3));
  char error[256];
  EXPECT_EQ(aorl_rt_open(temp_file("absent.aorlrt").c_str(), nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr("absent.aorlrt"));

  const auto truncated = temp_file("truncated.aorlrt");
  write_bytes(truncated, bytes, bytes.size() / 2);
  EXPECT_EQ(aorl_rt_open(truncated.c_str(), nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr("truncated"));

  auto newer = bytes;
  newer[8] = AORL_RT_FORMAT_VERSION + 1;
  EXPECT_EQ(aorl_rt_open_memory(newer.data(), newer.size(), nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr("newer"));

  // A short error buffer is truncated, still NUL-terminated.
  char tiny[8];
  EXPECT_EQ(aorl_rt_open_memory(newer.data(), newer.size(), nullptr, tiny, sizeof(tiny)), nullptr);
  EXPECT_EQ(std::string(tiny).size(), 7u);
  EXPECT_EQ(aorl_rt_open(nullptr, nullptr, error, sizeof(error)), nullptr);
  EXPECT_EQ(aorl_rt_open_memory(nullptr, 0, nullptr, nullptr, 0), nullptr);
}

TEST(RtCApi, DevicesFoldersAndEmptyNamesAreRefusedByName) {
  // /dev/zero was read forever; a folder and "" gave messages that did not say which file.
  char error[256];
  EXPECT_EQ(aorl_rt_open("/dev/zero", nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr("/dev/zero: is not a regular file"));
  const auto folder = temp_file("folder.aorlrt");
  std::filesystem::create_directories(folder);
  EXPECT_EQ(aorl_rt_open(folder.c_str(), nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr(folder.string() + ": is a folder"));
  EXPECT_EQ(aorl_rt_open("", nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr("file name is empty"));
}

TEST(RtCApi, AFileOverTheSizeLimitIsRefusedWithoutReadingIt) {
  // A sparse file one byte past the limit: refused with its name (and without 1 GiB of memory per read).
  const auto big = temp_file("huge.aorlrt");
  { std::ofstream(big, std::ios::binary | std::ios::trunc) << "x"; }
  std::filesystem::resize_file(big, kMaxFileBytes + 1);
  char error[256];
  EXPECT_EQ(aorl_rt_open(big.c_str(), nullptr, error, sizeof(error)), nullptr);
  EXPECT_THAT(error, HasSubstr(big.string() + ": larger than"));
  std::filesystem::remove(big);
}

TEST(RtCApi, NullHandlesAreHarmless) {
  float v[2] = {0.0f, 0.0f};
  EXPECT_EQ(aorl_rt_step(nullptr, v, v, v), AORL_RT_BAD_ARGUMENT);
  aorl_rt_reset(nullptr);
  aorl_rt_reset_counters(nullptr);
  aorl_rt_close(nullptr);
  aorl_rt_counters c;
  c.steps = 5;
  aorl_rt_get_counters(nullptr, &c);
  EXPECT_EQ(c.steps, 0u);
  EXPECT_EQ(aorl_rt_action_size(nullptr), 0);
  EXPECT_EQ(aorl_rt_command_history(nullptr), 0);
  EXPECT_STREQ(aorl_rt_description(nullptr), "");
  const auto bytes = encode(random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3));
  aorl_rt_policy* p = aorl_rt_open_memory(bytes.data(), bytes.size(), nullptr, nullptr, 0);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(aorl_rt_step(p, nullptr, v, v), AORL_RT_BAD_ARGUMENT);
  aorl_rt_close(p);
}

TEST(RtCApi, ReportsTheCommandHistoryOfAVersion2File) {
  const auto bytes = encode(random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3, 3));
  aorl_rt_policy* p = aorl_rt_open_memory(bytes.data(), bytes.size(), nullptr, nullptr, 0);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(aorl_rt_command_history(p), 3);
  EXPECT_EQ(aorl_rt_command_integral(p), 0);
  EXPECT_EQ(aorl_rt_observation_size(p), 2);  // the caller's sizes are those of the paper's state
  EXPECT_EQ(aorl_rt_action_size(p), 2);
  aorl_rt_close(p);
}

TEST(RtCApi, ReportsTheCommandIntegralOfAVersion3File) {
  const auto bytes = encode(random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3, 1, true));
  aorl_rt_policy* p = aorl_rt_open_memory(bytes.data(), bytes.size(), nullptr, nullptr, 0);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(aorl_rt_command_integral(p), 1);
  EXPECT_EQ(aorl_rt_command_history(p), 1);
  EXPECT_EQ(aorl_rt_observation_size(p), 2);
  aorl_rt_close(p);
  EXPECT_EQ(aorl_rt_command_integral(nullptr), 0);
}

TEST(RtCApi, ReportsTheInputMemoryOfAVersion4File) {
  const auto bytes = encode(random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3, 1, true, {10, 1000}));
  aorl_rt_policy* p = aorl_rt_open_memory(bytes.data(), bytes.size(), nullptr, nullptr, 0);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(aorl_rt_input_memory(p, 0), 10);
  EXPECT_EQ(aorl_rt_input_memory(p, 1), 1000);
  EXPECT_EQ(aorl_rt_input_memory(p, 2), 0);
  EXPECT_EQ(aorl_rt_input_memory(p, -1), 0);
  EXPECT_EQ(aorl_rt_command_integral(p), 1);
  EXPECT_EQ(aorl_rt_observation_size(p), 2);  // the averages are the policy's own, not the caller's
  const float o[2] = {0.1f, -0.2f}, a[2] = {0.0f, 0.0f};
  float u[2];
  EXPECT_EQ(aorl_rt_step(p, o, a, u), AORL_RT_OK);
  aorl_rt_close(p);
  EXPECT_EQ(aorl_rt_input_memory(nullptr, 0), 0);
}

#ifdef AORL_RT_EMBED
// Runs the example program built beside the tests.
test_support::CommandResult run_example(const std::string& args) {
  return test_support::run_command(AORL_RT_EMBED, args);
}

TEST(RtCApi, EmbeddingExampleRuns) {
  Model m = random_model(2, 2, 64, 64, Gate::kHardSigmoidKeras, 1.0f, 21);
  m.description = "embedding example model";
  const auto file = temp_file("embed.aorlrt");
  save(m, file);
  const test_support::CommandResult r = run_example(file.string() + " 2000");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("policy: embedding example model"));
  EXPECT_THAT(r.output, HasSubstr("sizes: obs=2 act=2 hist=1 lstm=64 fc=64 limit=1"));
  EXPECT_THAT(r.output, HasSubstr("steps=2000 nonfinite_inputs=1 nonfinite_outputs=0"));
  EXPECT_THAT(r.output, HasSubstr("fallbacks_seen=1"));

  const test_support::CommandResult bad = run_example(temp_file("absent.aorlrt").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_THAT(bad.output, HasSubstr("cannot open"));
}
#endif

}  // namespace
}  // namespace aorl::rt
