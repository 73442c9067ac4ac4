// The lab commands as a user runs them: aorl stream, aorl bench-emulator as a separate process (killed and restarted
// under a running environment), aorl simulate/train/evaluate --bench and aorl lab-sweep.

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_env.hpp"
#include "aorl/lab/experiments.hpp"
#include "aorl/lab/stream.hpp"
#include "../support/command.hpp"
#include "lab_test_support.hpp"

namespace aorl::lab {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using test_support::run_aorl;

class LabCli : public testing::StreamFolder {};

TEST_F(LabCli, StreamCommandsCreateWriteReadAndDescribe) {
  const std::string name = unique("poke");
  auto r = run_aorl("stream create " + name + " --shape 2x1 --type f32");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("1544 bytes"));
  r = run_aorl("stream write " + name + " 0.125 -2.5");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_aorl("stream read " + name);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output, "0.125 -2.5\n");
  r = run_aorl("stream info " + name);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("version       2.00"));
  EXPECT_THAT(r.output, HasSubstr("cnt0 cnt1     1 0"));
  // The stream is the library's: same file, same values.
  std::vector<double> v(2);
  ASSERT_TRUE(Stream::open(name).read(v).ok);
  EXPECT_EQ(v[1], -2.5);
  EXPECT_NE(run_aorl("stream write " + name + " 1 2 3").status, 0);
  EXPECT_NE(run_aorl("stream create x --shape 2x0").status, 0);
  EXPECT_EQ(run_aorl("stream rm " + name).status, 0);
  r = run_aorl("stream read " + name);
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr(name));
}

// The emulator as its own process under a bench environment: killed with SIGKILL (its files stay, frozen) and started
// again (new files), the environment reconnects and the loop goes on.
// Streams other programs wrote badly: each is an error naming the stream (exit status 1 or 2), none a crash (the
// status of a signal is -1 here).
TEST_F(LabCli, HostileStreamsAreErrorsNotCrashes) {
  // A shape whose byte count wraps around 2^64 was accepted as a 1536-byte file, then SIGSEGV on write.
  auto r = run_aorl("stream create wrap --shape 2147483648x1073741824 --type f64");
  EXPECT_GT(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("needs more than 2^62 bytes"));
  EXPECT_FALSE(std::filesystem::exists(Stream::path_of("wrap")));

  // Garbage semaphore bytes: SIGABRT in sem_post.
  const std::string sem = unique("sem");
  ASSERT_EQ(run_aorl("stream create " + sem + " --shape 2x1 --type f32").status, 0);
  {
    std::fstream f(Stream::path_of(sem), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(392);
    const std::string garbage(744 - 392, '\xff');
    f.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  r = run_aorl("stream write " + sem + " 1 2");
  EXPECT_GT(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("semaphore 0 is not an initialised POSIX semaphore"));
  r = run_aorl("stream read " + sem + " --follow --count 1 --timeout 0.1");
  EXPECT_GT(r.status, 0) << r.output;

  // Names that reach outside the stream folder.
  const auto victim = dir_.parent_path() / ("victim" + std::to_string(::getpid()) + ".im.shm");
  { std::ofstream(victim) << "not a stream"; }
  const std::string outside = "../" + victim.stem().stem().string();
  r = run_aorl("stream info " + outside);
  EXPECT_GT(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("without '/'"));
  EXPECT_GT(run_aorl("stream rm " + outside).status, 0);
  EXPECT_TRUE(std::filesystem::exists(victim));
  std::filesystem::remove(victim);

  // Values an integer stream cannot hold are stored saturated, with a warning.
  const std::string u8 = unique("u8");
  ASSERT_EQ(run_aorl("stream create " + u8 + " --shape 3 --type u8").status, 0);
  r = run_aorl("stream write " + u8 + " 300 nan 7");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("warning: stream " + u8 + ": 2 of 3 values do not fit u8"));
  EXPECT_EQ(run_aorl("stream read " + u8).output, "255 0 7\n");
  r = run_aorl("stream write " + u8 + " 1 2 3");
  EXPECT_THAT(r.output, Not(HasSubstr("warning")));
}

// A bench whose streams exist but which nobody writes gave "RMS 0.0000", exit 0.
TEST_F(LabCli, SimulateOnABenchThatSendsNoFrameFails) {
  const std::string prefix = unique("mute_");
  Stream cog = Stream::create({prefix + "cog", {2, 1}, DataType::f32});
  Stream cmd = Stream::create({prefix + "cmd", {2, 1}, DataType::f32});
  const auto out = dir_ / "mute";
  const auto r = run_aorl("simulate --scenario lab-vibrations --bench " + prefix +
                          " --gain 0.3 --seconds 0.5 --set bench.timeout_s=0.02 --set bench.max_outage_s=0.04 "
                          "--set bench.settle_frames=0 --out " + out.string());
  EXPECT_GT(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--bench " + prefix + ": none of the"));
  EXPECT_FALSE(std::filesystem::exists(out / "summary.json"));
}

TEST_F(LabCli, EnvironmentSurvivesAKilledAndRestartedEmulatorProcess) {
  const std::string prefix = unique("proc_");
  const std::vector<std::string> args{"bench-emulator", "--scenario", "lab-vibrations", "--prefix", prefix,
                                      "--lockstep", "--lockstep-timeout", "0.2"};
  auto emulator = std::make_unique<ChildProcess>(AORL_BINARY, args, dir_ / "emulator1.log");
  config::Scenario s = config::load_scenario("lab-vibrations", {"bench.timeout_s=0.1"});
  BenchEnvironment bench(s, parse_bench_params(s), prefix);
  EXPECT_TRUE(bench.has_truth());
  control::Integrator integrator(0.4);
  const control::Telemetry t = control::run_closed_loop(bench, integrator, 1, 200);
  EXPECT_EQ(bench.faults().timeouts, 0u);
  EXPECT_GT(t.observation.cwiseAbs().maxCoeff(), 0.0);

  std::unique_ptr<ChildProcess> second;
  bench.on_stall([&](const BenchFaults& f) {
    if (f.timeouts == 2 && !second) second = std::make_unique<ChildProcess>(AORL_BINARY, args, dir_ / "emulator2.log");
  });
  ::kill(emulator->pid(), SIGKILL);
  emulator->stop();
  bool resumed = false;
  for (int k = 0; k < 50 && !resumed; ++k) resumed = bench.step(Eigen::Vector2d::Zero()).done;
  EXPECT_TRUE(resumed);
  EXPECT_EQ(bench.faults().reconnects, 1u);
  EXPECT_GE(bench.faults().outages, 1u);
  bench.reset(2);
  for (int k = 0; k < 20; ++k) ASSERT_FALSE(bench.step(Eigen::Vector2d::Zero()).done);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->stop(), 0);  // SIGTERM: a clean stop
}

TEST_F(LabCli, SimulateOnTheEmulatorRecordsTheBenchAndItsTelemetry) {
  const std::string prefix = unique("sim_");
  // The emulator runs a delay that holds 7 commands; the client's [bench] table keeps the default 1: bench.toml records
  // both, the bench's from its COG keywords.
  ChildProcess emulator(AORL_BINARY,
                        {"bench-emulator", "--scenario", "lab-powerlaw", "--prefix", prefix, "--lockstep", "--set",
                         "bench.delay.dwell_frames=7"},
                        dir_ / "emulator.log");
  const auto out = dir_ / "sim";
  const auto r = run_aorl("simulate --scenario lab-powerlaw --bench " + prefix +
                          " --gain 0.4 --seconds 30 --seed 3 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(out / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(in);
  EXPECT_EQ(summary.at("bench").at("prefix"), prefix);
  EXPECT_EQ(summary.at("bench").at("timeouts"), 0);
  EXPECT_TRUE(summary.at("bench").at("truth").get<bool>());
  EXPECT_GT(summary.at("bench").at("rms_measured").at("rms").get<double>(), 0.0);
  std::ifstream toml_file(out / "bench.toml");
  const std::string toml((std::istreambuf_iterator<char>(toml_file)), std::istreambuf_iterator<char>());
  EXPECT_NE(toml.find("dwell_frames = 1.0"), std::string::npos) << toml;
  EXPECT_NE(toml.find("#   DLYDWELL        = 7  / mean commands a drawn delay holds"), std::string::npos) << toml;
  EXPECT_NE(toml.find("#   SCENARIO        = 'lab-powerlaw'"), std::string::npos) << toml;
  const io::CsvTable t = io::read_fits(out / "bench_telemetry" / "episode_000001.fits");
  EXPECT_EQ(t.data.rows(), 541);  // 30 s at 18 Hz, and frame 0
  EXPECT_EQ(emulator.stop(), 0);
}

// A gain search on a bench records its runs as they end; the same command after an interruption reuses them, and an
// interruption says where they are.
TEST_F(LabCli, GainSearchOnTheBenchGoesOnFromTheRunsOfAnInterruptedOne) {
  const std::string prefix = unique("gs_");
  ChildProcess emulator(AORL_BINARY, {"bench-emulator", "--scenario", "lab-powerlaw", "--prefix", prefix, "--lockstep"},
                        dir_ / "emulator.log");
  const auto out = dir_ / "sim";
  const std::string command = "simulate --scenario lab-powerlaw --bench " + prefix +
                              " --tune-seconds 3 --seconds 3 --seed 3 --out " + out.string();
  const auto recorded = [&out] {
    std::ifstream in(out / "gain_search.json");
    return nlohmann::json::parse(in);
  };
  const auto first = run_aorl(command);
  ASSERT_EQ(first.status, 0) << first.output;
  EXPECT_FALSE(std::filesystem::exists(out / "gain_search.partial.json"));  // removed once the search ends
  const nlohmann::json full = recorded();
  const auto gains = full.at("gains").get<std::vector<double>>();
  ASSERT_GT(gains.size(), 20u);

  // As if interrupted after the first 4 runs (the coarse scan's lowest gains), with their RMS marked (x10).
  nlohmann::json partial{{"inputs", full.at("inputs")}, {"gains", nlohmann::json::array()},
                         {"rms_values", nlohmann::json::array()}};
  for (std::size_t k = 0; k < 4; ++k) {
    partial["gains"].push_back(gains[k]);
    partial["rms_values"].push_back(10.0 * full.at("rms_values")[k].get<double>());
  }
  io::write_json(out / "gain_search.partial.json", partial);
  const auto again = run_aorl(command);
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_THAT(again.output, HasSubstr("reusing the 4 runs of an interrupted gain search recorded in"));
  // Not on a terminal: a line per run made, numbered after the reused ones.
  EXPECT_THAT(again.output, HasSubstr("tuning the integrator gain on the bench: run 5 of "));
  EXPECT_THAT(again.output, Not(HasSubstr("tuning the integrator gain on the bench: run 4 of ")));
  const nlohmann::json resumed = recorded();
  EXPECT_EQ(resumed.at("gains").get<std::vector<double>>(), gains);
  for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ(resumed.at("rms_values")[k], partial.at("rms_values")[k]);
  EXPECT_FALSE(std::filesystem::exists(out / "gain_search.partial.json"));

  // Runs of another search (here another seed) are not reused.
  partial["inputs"]["seed"] = 4;
  io::write_json(out / "gain_search.partial.json", partial);
  const auto other = run_aorl(command);
  ASSERT_EQ(other.status, 0) << other.output;
  EXPECT_THAT(other.output, HasSubstr("gain_search.partial.json is of another search: its runs are not reused"));
  const nlohmann::json searched = recorded();
  for (std::size_t k = 0; k < 4; ++k) EXPECT_NE(searched.at("rms_values")[k], partial.at("rms_values")[k]);
  EXPECT_EQ(emulator.stop(), 0);

  // Ctrl-C in a search on a real-time bench (18 frames a run, about 1 s each): the runs made are kept, and it says so.
  const std::string realtime = unique("gt_");
  ChildProcess bench(AORL_BINARY, {"bench-emulator", "--scenario", "lab-powerlaw", "--prefix", realtime},
                     dir_ / "realtime.log");
  const auto stopped = dir_ / "stopped";
  ChildProcess search(AORL_BINARY,
                      {"simulate", "--scenario", "lab-powerlaw", "--bench", realtime, "--tune-seconds", "1",
                       "--seconds", "3", "--out", stopped.string()},
                      dir_ / "search.log");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!std::filesystem::exists(stopped / "gain_search.partial.json") && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(std::filesystem::exists(stopped / "gain_search.partial.json"));
  ::kill(search.pid(), SIGINT);
  for (int i = 0; i < 100 && search.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(search.stop(), 128 + SIGINT);
  std::ifstream log_file(dir_ / "search.log");
  const std::string log((std::istreambuf_iterator<char>(log_file)), std::istreambuf_iterator<char>());
  EXPECT_THAT(log, HasSubstr("gain search interrupted; each run made so far is kept in " +
                             (stopped / "gain_search.partial.json").string()));
  std::ifstream kept_file(stopped / "gain_search.partial.json");
  EXPECT_GE(nlohmann::json::parse(kept_file).at("gains").size(), 1u);
  EXPECT_FALSE(std::filesystem::exists(stopped / "gain_search.json"));
  EXPECT_EQ(bench.stop(), 0);
}

// Training and evaluation over the streams, as on a real bench: every collected episode is recorded, the report is
// rendered at the end of train (and not with --no-report).
TEST_F(LabCli, TrainAndEvaluateOverTheEmulator) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const std::string prefix = unique("rl_");
  // The bench stalls for 1 s once, in the first training episode (emulator frame 2800: after the ~2,700 frames of the
  // gain search on the bench and the integrator's baseline episode).
  ChildProcess emulator(AORL_BINARY,
                        {"bench-emulator", "--scenario", "lab-vibrations", "--prefix", prefix, "--lockstep",
                         "--stall-after", "2800", "--stall-seconds", "1"},
                        dir_ / "emulator.log");
  const auto train = dir_ / "train";
  // A short training of lab-vibrations; the episodes and where it runs are added.
  const std::string train_args =
      "train --scenario lab-vibrations --set loop.episode_length=100 --set bench.timeout_s=0.2 --tune-seconds 5"
      " --rdpg warmup_episodes=1 --rdpg train_steps_per_episode=4 --rdpg batch_size=4 --rdpg sequence_length=10"
      " --rdpg burn_in=5 --rdpg eval_every=3 --rdpg eval_episodes=1 --rdpg critic_warmup_steps=0"
      " --rdpg pretrain_steps=10 --out " + train.string();
  const auto r = run_aorl(train_args + " --bench " + prefix + " --episodes 3");
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(train / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(in);
  EXPECT_EQ(summary.at("bench").at("prefix"), prefix);
  // The stall paused training (timeouts, one outage) and cut one episode short; training then went on to the end.
  EXPECT_GE(summary.at("bench").at("timeouts").get<int>(), 2) << r.output;
  EXPECT_EQ(summary.at("bench").at("outages"), 1);
  EXPECT_THAT(r.output, HasSubstr("training paused, corrector held"));
  EXPECT_EQ(summary.at("episodes"), 3);
  EXPECT_GT(summary.at("iterations").get<int>(), 200);
  EXPECT_LT(summary.at("iterations").get<int>(), 300);
  // The gain search, 3 training episodes and the evaluations all ran on the bench and were recorded.
  std::size_t recorded = 0;
  for (const auto& e : std::filesystem::directory_iterator(train / "bench_telemetry")) recorded += e.is_regular_file();
  EXPECT_GE(recorded, 3u);
  EXPECT_TRUE(std::filesystem::exists(train / "policy" / "policy.pt"));
  EXPECT_TRUE(std::filesystem::exists(train / "index.html"));
  EXPECT_TRUE(std::filesystem::exists(train / "figures" / "training_curve.png"));
  // The search is recorded with the bench it ran on: its prefix and the emulator's keywords.
  std::ifstream gin(train / "gain_search.json");
  const nlohmann::json gain = nlohmann::json::parse(gin);
  EXPECT_EQ(gain.at("gain"), summary.at("integrator_gain"));
  EXPECT_EQ(gain.at("inputs").at("bench"), prefix);
  EXPECT_THAT(gain.at("inputs").at("bench_keywords").dump(), HasSubstr("DLYDWELL = 1"));

  // The run resumed in the simulator, same scenario: another environment, so the best policy is chosen again.
  const auto resumed = run_aorl(train_args + " --episodes 4 --no-report --resume");
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_THAT(resumed.output, HasSubstr("resuming on another environment than the checkpoint's (the bench " + prefix +
                                        " before, the simulator now)"));
  EXPECT_THAT(resumed.output, Not(HasSubstr("keys that differ")));
  EXPECT_TRUE(std::filesystem::exists(train / "policy_best_to_episode_3" / "policy.pt"));

  const auto eval = dir_ / "eval";
  const auto e = run_aorl("evaluate --scenario lab-vibrations --bench " + prefix + " --policy " +
                          (train / "policy").string() + " --seconds 20 --tune-seconds 5 --no-report --out " +
                          eval.string());
  ASSERT_EQ(e.status, 0) << e.output;
  std::ifstream ein(eval / "summary.json");
  const nlohmann::json es = nlohmann::json::parse(ein);
  EXPECT_EQ(es.at("bench").at("timeouts"), 0);
  EXPECT_TRUE(es.at("bench").at("truth").get<bool>());
  // The optimal integrator corrects the lab's slow vibrations on the emulated bench.
  EXPECT_LT(es.at("rms_integrator").get<double>(), 0.9 * es.at("rms_open_loop").get<double>());
  EXPECT_NEAR(es.at("ratio").get<double>(), es.at("rms_integrator").get<double>() / es.at("rms_rl").get<double>(),
              1e-12);
  EXPECT_FALSE(std::filesystem::exists(eval / "index.html"));
  EXPECT_EQ(emulator.stop(), 0);

  // The sweep with the policy: an rl column, and the frequencies where it is not below the integrator are counted
  // from that column.
  const auto sweep = dir_ / "sweep_rl";
  const auto s = run_aorl("lab-sweep --frequencies 0,0.3,1.6 --frames 200 --policy " + (train / "policy").string() +
                          " --no-report --out " + sweep.string());
  ASSERT_EQ(s.status, 0) << s.output;
  const io::CsvTable t = io::read_csv(sweep / "rms_vs_frequency.csv");
  ASSERT_EQ(t.columns, (std::vector<std::string>{"frequency_hz", "rms_integrator", "rms_rl", "rms_open_loop"}));
  std::vector<double> not_below;
  for (Eigen::Index row = 0; row < t.data.rows(); ++row) {
    if (!(t.data(row, 2) < t.data(row, 1))) not_below.push_back(t.data(row, 0));
  }
  std::ifstream sin(sweep / "summary.json");
  const nlohmann::json ss = nlohmann::json::parse(sin);
  EXPECT_EQ(ss.at("rl_below_integrator").at("of"), 3);
  EXPECT_EQ(ss.at("rl_below_integrator").at("frequencies").get<std::size_t>(), 3 - not_below.size());
  EXPECT_EQ(ss.at("rl_below_integrator").at("not_below_hz").get<std::vector<double>>(), not_below);
  EXPECT_THAT(s.output, HasSubstr(fmt::format("RL below the integrator at {} of 3 frequencies", 3 - not_below.size())));
}

// A stop that comes while the bench is stalled (here the time budget, reached during a 60 s stall that begins in the
// first episode, at emulator frame 2800 as above) ends the wait at the next timeout: the run learns from what it
// collected (4 training steps; no pre-training, which would see the stop and be left for a resumed run), writes its
// checkpoint and policy and does not evaluate the final policy on a silent bench.
TEST_F(LabCli, TrainStoppedDuringABenchStallSkipsTheFinalEvaluation) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const std::string prefix = unique("lost_");
  ChildProcess emulator(AORL_BINARY,
                        {"bench-emulator", "--scenario", "lab-vibrations", "--prefix", prefix, "--lockstep",
                         "--stall-after", "2800", "--stall-seconds", "60"},
                        dir_ / "emulator.log");
  const auto train = dir_ / "train";
  const auto started = std::chrono::steady_clock::now();
  const auto r = run_aorl("train --scenario lab-vibrations --set loop.episode_length=100 --set bench.timeout_s=0.2 "
                          "--bench " + prefix +
                          " --episodes 50 --tune-seconds 5 --time-budget 1 --rdpg warmup_episodes=1"
                          " --rdpg train_steps_per_episode=4 --rdpg batch_size=4 --rdpg sequence_length=10"
                          " --rdpg burn_in=5 --rdpg eval_every=0 --rdpg eval_episodes=1 --rdpg critic_warmup_steps=0"
                          " --rdpg pretrain_steps=0"
                          " --no-report --out " + train.string());
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_LT(elapsed, 40.0) << "waited for the stall to end";
  std::ifstream in(train / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(in);
  EXPECT_EQ(summary.at("stopped_by"), "time budget");
  EXPECT_GE(summary.at("bench").at("interrupted").get<int>(), 1) << r.output;
  EXPECT_TRUE(summary.at("rms_rl").is_null());
  EXPECT_TRUE(summary.at("ratio").is_null());
  EXPECT_EQ(summary.at("final_evaluation"), "skipped: the bench stopped answering");
  EXPECT_THAT(r.output, HasSubstr("not evaluated: the bench stopped answering"));
  EXPECT_TRUE(std::filesystem::exists(train / "checkpoint.pt"));
  EXPECT_TRUE(std::filesystem::exists(train / "policy" / "policy.pt"));
  EXPECT_EQ(emulator.stop(), 0);
}

TEST_F(LabCli, LabSweepWritesRmsAgainstFrequency) {
  const auto out = dir_ / "sweep";
  const auto r = run_aorl("lab-sweep --frequencies 0.3,1.6 --frames 400 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const io::CsvTable t = io::read_csv(out / "rms_vs_frequency.csv");
  ASSERT_EQ(t.columns, (std::vector<std::string>{"frequency_hz", "rms_integrator", "rms_open_loop"}));
  ASSERT_EQ(t.data.rows(), 2);
  // The gain-0.6 integrator corrects a slow vibration and amplifies one outside its bandwidth (paper: from 1.25 Hz).
  EXPECT_LT(t.data(0, 1), 0.5 * t.data(0, 2));
  EXPECT_GT(t.data(1, 1), t.data(1, 2));
  EXPECT_TRUE(std::filesystem::exists(out / "f_0.300" / "scenario.toml"));
  EXPECT_TRUE(std::filesystem::exists(out / "f_1.600" / "bench_integrator" / "episode_000001.fits"));
}

}  // namespace
}  // namespace aorl::lab
