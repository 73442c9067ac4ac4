// End-to-end runs of the real-time runtime commands: aorl export, aorl latency, and aorl simulate with a policy
// through LibTorch and through the runtime.

#ifdef AORL_HAVE_TORCH

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/command.hpp"

#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/networks.hpp"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using aorl::test_support::CommandResult;
using aorl::test_support::run_aorl;

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

// A policy directory holding a randomly initialised paper-sized actor with a small output layer (so that the loop
// does not run away), as `aorl train` would write it.
fs::path make_policy(const fs::path& dir) {
  torch::manual_seed(17);
  aorl::rl::NetworkConfig n;
  n.output_init = 3e-3;
  aorl::rl::Actor actor(n);
  torch::serialize::OutputArchive archive;
  aorl::rl::write_header(archive, {aorl::rl::kPolicyKind, aorl::rl::kPolicyFormatVersion, n.describe(), ""});
  torch::serialize::OutputArchive sub;
  actor->save(sub);
  archive.write("actor", sub);
  aorl::rl::save_archive(archive, dir / "policy" / aorl::rl::kPolicyFile);
  return dir / "policy";
}

fs::path fresh_dir(const std::string& name) {
  const auto dir = fs::temp_directory_path() / ("aorl_cli_rt_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(CliRuntime, SimulateWithBothRuntimesAgrees) {
  const auto dir = fresh_dir("simulate");
  const fs::path policy = make_policy(dir);
  // No policy.aorlrt yet: --runtime rt exports on the fly.
  const CommandResult rt = run_aorl("simulate --controller rl --runtime rt --policy " + policy.string() +
                        " --seconds 1 --out " + (dir / "rt").string());
  ASSERT_EQ(rt.status, 0) << rt.output;
  EXPECT_FALSE(fs::exists(policy / "policy.aorlrt"));
  const CommandResult torch = run_aorl("simulate --controller rl --policy " + policy.string() + " --seconds 1 --out " +
                           (dir / "torch").string());
  ASSERT_EQ(torch.status, 0) << torch.output;
  const auto a = read_json(dir / "rt" / "summary.json");
  const auto b = read_json(dir / "torch" / "summary.json");
  EXPECT_EQ(a.at("runtime"), "rt");
  EXPECT_EQ(b.at("runtime"), "torch");
  EXPECT_THAT(a.at("policy_source").get<std::string>(), HasSubstr("exported on the fly"));
  EXPECT_EQ(a.at("rt_nonfinite_inputs"), 0);
  EXPECT_NEAR(a.at("rms").get<double>(), b.at("rms").get<double>(), 1e-4 * b.at("rms").get<double>());

  // After `aorl export` the file is used.
  const CommandResult exported = run_aorl("export --policy " + policy.string());
  ASSERT_EQ(exported.status, 0) << exported.output;
  EXPECT_THAT(exported.output, HasSubstr("lstm=64 fc=64 gate=hard_sigmoid_keras"));
  ASSERT_TRUE(fs::exists(policy / "policy.aorlrt"));
  const CommandResult again = run_aorl("simulate --controller rl --runtime rt --policy " + policy.string() +
                           " --seconds 1 --out " + (dir / "rt2").string());
  ASSERT_EQ(again.status, 0) << again.output;
  const auto c = read_json(dir / "rt2" / "summary.json");
  EXPECT_EQ(c.at("policy_source"), (policy / "policy.aorlrt").string());
  EXPECT_EQ(c.at("rms"), a.at("rms"));  // the file holds exactly what was exported on the fly

  // A policy.pt newer than its runtime file (trained further) makes the file stale: exported on the fly again.
  fs::last_write_time(policy / "policy.pt", fs::last_write_time(policy / "policy.aorlrt") + std::chrono::seconds(5));
  const CommandResult stale = run_aorl("simulate --controller rl --runtime rt --policy " + policy.string() +
                           " --seconds 0.2 --out " + (dir / "rt_stale").string());
  ASSERT_EQ(stale.status, 0) << stale.output;
  EXPECT_THAT(read_json(dir / "rt_stale" / "summary.json").at("policy_source").get<std::string>(),
              HasSubstr("exported on the fly"));

  // The runtime file alone is enough for --runtime rt.
  const CommandResult file_only =
      run_aorl("simulate --controller rl --runtime rt --policy " + (policy / "policy.aorlrt").string() +
               " --seconds 0.2 --out " + (dir / "rt3").string());
  EXPECT_EQ(file_only.status, 0) << file_only.output;
}

TEST(CliRuntime, EvaluateThroughTheRuntime) {
  if (run_aorl("--help").output.find("evaluate") == std::string::npos) GTEST_SKIP() << "built without `aorl evaluate`";
  const auto dir = fresh_dir("evaluate");
  const fs::path policy = make_policy(dir);
  const CommandResult rt = run_aorl("evaluate --runtime rt --policy " + policy.string() +
                        " --seconds 0.5 --tune-seconds 0.2 --out " + (dir / "rt").string());
  ASSERT_EQ(rt.status, 0) << rt.output;
  const CommandResult torch = run_aorl("evaluate --policy " + policy.string() +
                                       " --seconds 0.5 --tune-seconds 0.2 --out " + (dir / "torch").string());
  ASSERT_EQ(torch.status, 0) << torch.output;
  const auto a = read_json(dir / "rt" / "summary.json");
  const auto b = read_json(dir / "torch" / "summary.json");
  EXPECT_EQ(a.at("runtime"), "rt");
  EXPECT_EQ(b.at("runtime"), "torch");  // the default
  EXPECT_NEAR(a.at("rms_rl").get<double>(), b.at("rms_rl").get<double>(), 1e-4 * b.at("rms_rl").get<double>());
  EXPECT_EQ(a.at("rms_integrator"), b.at("rms_integrator"));
  EXPECT_TRUE(a.at("integrator_gain_searched").get<bool>());
  // --gain skips the search: the reference integrator is the given one, and with the searched gain the same runs.
  const double searched = a.at("integrator_gain").get<double>();
  const CommandResult given = run_aorl("evaluate --policy " + policy.string() + " --seconds 0.5 --gain " +
                                       fmt::format("{:.17g}", searched) + " --no-report --out " +
                                       (dir / "given").string());
  ASSERT_EQ(given.status, 0) << given.output;
  EXPECT_EQ(given.output.find("tuning the integrator gain"), std::string::npos) << given.output;
  const auto c = read_json(dir / "given" / "summary.json");
  EXPECT_FALSE(c.at("integrator_gain_searched").get<bool>());
  EXPECT_EQ(c.at("integrator_gain").get<double>(), searched);
  EXPECT_EQ(c.at("rms_integrator"), b.at("rms_integrator"));
  EXPECT_EQ(c.at("rms_rl"), b.at("rms_rl"));
  EXPECT_NE(run_aorl("evaluate --policy " + policy.string() + " --gain 0 --out " + (dir / "bad").string()).status, 0);

  // The search is recorded in DIR/gain_search.json; one beside the policy's folder (a training's) is read instead of
  // searching when it is of the same search. Its gain edited, to see that it is the one used.
  auto record = read_json(dir / "torch" / "gain_search.json");
  EXPECT_EQ(record.at("gain").get<double>(), searched);
  record["gain"] = 0.123;
  std::ofstream(dir / "gain_search.json") << record.dump();
  const CommandResult reused = run_aorl("evaluate --policy " + policy.string() +
                                        " --seconds 0.5 --tune-seconds 0.2 --no-report --out " +
                                        (dir / "reused").string());
  ASSERT_EQ(reused.status, 0) << reused.output;
  EXPECT_THAT(reused.output, HasSubstr("integrator gain 0.123 from"));
  EXPECT_EQ(reused.output.find("tuning the integrator gain"), std::string::npos) << reused.output;
  const auto d = read_json(dir / "reused" / "summary.json");
  EXPECT_EQ(d.at("integrator_gain").get<double>(), 0.123);
  EXPECT_TRUE(d.at("integrator_gain_searched").get<bool>());
  EXPECT_EQ(read_json(dir / "reused" / "gain_search.json").at("gain").get<double>(), 0.123);
  // Another --tune-seconds is another search: run again, and the differing input named.
  const CommandResult other = run_aorl("evaluate --policy " + policy.string() +
                                       " --seconds 0.5 --tune-seconds 0.3 --no-report --out " +
                                       (dir / "other").string());
  ASSERT_EQ(other.status, 0) << other.output;
  EXPECT_THAT(other.output, HasSubstr("(inputs that differ: seconds_per_gain): searching again"));
  EXPECT_NE(read_json(dir / "other" / "summary.json").at("integrator_gain").get<double>(), 0.123);
}

TEST(CliRuntime, EvaluateWithASupervisorHandsTheLoopToTheIntegrator) {
  if (run_aorl("--help").output.find("evaluate") == std::string::npos) GTEST_SKIP() << "built without `aorl evaluate`";
  const auto dir = fresh_dir("evaluate_supervised");
  const fs::path policy = make_policy(dir);  // an untrained actor: nearly the open loop
  const std::string common = " --policy " + policy.string() + " --seconds 0.5 --tune-seconds 0.2 --no-report";
  const CommandResult plain = run_aorl("evaluate" + common + " --out " + (dir / "plain").string());
  ASSERT_EQ(plain.status, 0) << plain.output;
  const CommandResult supervised =
      run_aorl("evaluate" + common + " --supervise 0.3 --supervise-frames 5 --out " + (dir / "sup").string());
  ASSERT_EQ(supervised.status, 0) << supervised.output;
  EXPECT_THAT(supervised.output, HasSubstr("supervised: the integrator took over"));
  const auto a = read_json(dir / "plain" / "summary.json");
  const auto b = read_json(dir / "sup" / "summary.json");
  EXPECT_FALSE(a.contains("supervisor"));
  const auto& s = b.at("supervisor");
  EXPECT_EQ(s.at("frames"), 500);
  EXPECT_GE(s.at("takeovers").get<int>(), 1);
  EXPECT_GT(s.at("fallback_frames").get<int>(), 0);
  EXPECT_LT(s.at("fallback_frames").get<int>(), 500);
  EXPECT_EQ(s.at("observation_limit_lambda_d"), 0.3);
  // The open and integrator rows are the same runs; the supervised RL row is much nearer the integrator.
  EXPECT_EQ(a.at("rms_integrator"), b.at("rms_integrator"));
  EXPECT_LT(b.at("rms_rl").get<double>(), 0.5 * a.at("rms_rl").get<double>());
  const CommandResult bad = run_aorl("evaluate" + common + " --supervise -1 --out " + (dir / "bad").string());
  EXPECT_NE(bad.status, 0);
  EXPECT_THAT(bad.output, HasSubstr("--supervise"));
}

TEST(CliRuntime, LatencyWritesItsReport) {
  const auto dir = fresh_dir("latency");
  const fs::path policy = make_policy(dir);
  const CommandResult r = run_aorl("latency --policy " + policy.string() + " --steps 3000 --warmup 200 --out " +
                       (dir / "lat").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto j = read_json(dir / "lat" / "latency.json");
  for (const char* key : {"median_us", "p99_us", "p999_us", "max_us", "torch_median_us", "max_abs_diff"}) {
    ASSERT_TRUE(j.contains(key)) << key;
  }
  EXPECT_GT(j.at("median_us").get<double>(), 0.0);
  EXPECT_LE(j.at("median_us").get<double>(), j.at("p99_us").get<double>());
  EXPECT_LE(j.at("p99_us").get<double>(), j.at("p999_us").get<double>());
  EXPECT_LE(j.at("p999_us").get<double>(), j.at("max_us").get<double>());
  EXPECT_LT(j.at("max_abs_diff").get<double>(), 1e-5);
  EXPECT_EQ(j.at("steps"), 3000);
}

TEST(CliRuntime, BadInputsAreClearErrors) {
  const auto dir = fresh_dir("bad");
  const fs::path policy = make_policy(dir);
  const CommandResult no_policy = run_aorl("simulate --controller rl --out " + (dir / "x").string());
  EXPECT_EQ(no_policy.status, 2) << no_policy.output;
  EXPECT_THAT(no_policy.output, HasSubstr("--policy"));
  const CommandResult bad_runtime = run_aorl("simulate --controller rl --runtime onnx --policy " + policy.string() +
                                             " --out " + (dir / "x").string());
  EXPECT_NE(bad_runtime.status, 0);
  {
    std::ofstream(policy / "policy.aorlrt") << "not a runtime file";
  }
  const CommandResult corrupt = run_aorl("simulate --controller rl --runtime rt --policy " +
                                         (policy / "policy.aorlrt").string() + " --out " + (dir / "x").string());
  EXPECT_EQ(corrupt.status, 2) << corrupt.output;
  const CommandResult missing = run_aorl("export --policy " + (dir / "nothing").string());
  EXPECT_EQ(missing.status, 2) << missing.output;
}

}  // namespace

#endif  // AORL_HAVE_TORCH
