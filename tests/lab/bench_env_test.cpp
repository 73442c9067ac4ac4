// The bench environment on the emulator (run in a thread, talking through real streams): the loop's timing against
// the simulator, closing the loop, reruns, the faults (stall, vanished bench, give-up) and the telemetry it records.

#include "aorl/lab/bench_env.hpp"

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <span>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"
#include "aorl/disturbance/sources.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/emulator.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "lab_test_support.hpp"

namespace aorl::lab {
namespace {

using namespace std::chrono_literals;

// The emulator in a thread of the test process; stopped and joined by the destructor.
class EmulatorThread {
 public:
  EmulatorThread(const config::Scenario& s, const BenchParams& p, EmulatorOptions o) {
    o.stop = &stop_;
    thread_ = std::thread([=, this] {
      try {
        report_ = run_emulator(s, p, o);
      } catch (const std::exception& e) {
        error_ = e.what();
      }
      finished_ = true;
    });
  }
  ~EmulatorThread() { stop(); }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  bool finished() const { return finished_; }
  const EmulatorReport& report() const { return report_; }
  const std::string& error() const { return error_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<bool> finished_{false};
  std::thread thread_;
  EmulatorReport report_;
  std::string error_;
};

class BenchEnvTest : public testing::StreamFolder {
 protected:
  EmulatorOptions lockstep(const std::string& prefix) const {
    EmulatorOptions o;
    o.prefix = prefix;
    o.lockstep = true;
    o.lockstep_timeout_s = 0.2;
    return o;
  }
};

// An 18 Hz scenario with one x vibration; `extra` is appended (e.g. a [bench] table).
config::Scenario lab_scenario(const std::string& extra, int lag = 2, int episode = 300,
                              const std::vector<std::string>& overrides = {}) {
  return config::parse_scenario(fmt::format("[loop]\nrate_hz = 18.0\nlag_frames = {}\nepisode_length = {}\n"
                                            "action_limit_rad = 1.0\n[sensor]\nmodel = \"linear\"\n"
                                            "[[disturbance.vibration]]\naxis = \"x\"\nfrequency_hz = 0.4\n"
                                            "amplitude = 0.05\n[[disturbance.vibration]]\naxis = \"y\"\n"
                                            "frequency_hz = 0.7\namplitude = 0.03\n{}",
                                            lag, episode, extra),
                                "bench_env.toml", ".", overrides);
}

// A fine, linear, wide SLM with a fixed delay: the bench then is the ideal loop of the simulator up to quantization.
std::string ideal_bench(int delay, const std::string& bench_keys = "") {
  return fmt::format("[bench]\nsettle_frames = 4\n{1}[bench.slm]\nlevels = 65536\nwindow_min = 1\nwindow_max = 65535\n"
                     "range_lambda_d = 2.0\nnonlinearity = 0.0\n[bench.delay]\nmin_frames = {0}\nmax_frames = {0}\n",
                     delay, bench_keys);
}

TEST_F(BenchEnvTest, TimingMatchesTheSimulatorForEveryFixedDelay) {
  for (int delay : {1, 2, 3}) {
    const config::Scenario s = lab_scenario(ideal_bench(delay), delay, 120);
    const BenchParams p = parse_bench_params(s);
    const std::string prefix = unique(fmt::format("t{}_", delay));
    EmulatorThread emulator(s, p, lockstep(prefix));
    BenchEnvironment bench(s, p, prefix);
    loop::TipTiltEnvironment sim(s);
    control::Integrator a(0.5), b(0.5);
    const control::Telemetry on_bench = control::run_closed_loop(bench, a, 5, 120);
    const control::Telemetry on_sim = control::run_closed_loop(sim, b, 5, 120);
    EXPECT_TRUE(bench.has_truth());
    for (Eigen::Index k = 0; k < 120; ++k) {
      ASSERT_NEAR(on_bench.observation(k, 0), on_sim.observation(k, 0), 1e-3) << "delay " << delay << " frame " << k;
      ASSERT_NEAR(on_bench.observation(k, 1), on_sim.observation(k, 1), 1e-3) << "delay " << delay << " frame " << k;
      ASSERT_DOUBLE_EQ(on_bench.disturbance(k, 0), on_sim.disturbance(k, 0)) << "delay " << delay << " frame " << k;
    }
    EXPECT_EQ(bench.faults().timeouts, 0u);
    EXPECT_EQ(bench.faults().truth_mismatches, 0u);
  }
}

TEST_F(BenchEnvTest, IntegratorClosesTheLoopOnTheLabBenchAndRerunsAreIdentical) {
  const config::Scenario s = lab_scenario("", 2, 400, {"sensor.noise_rms=0.002"});
  const BenchParams p = parse_bench_params(s);  // the paper's bench: 8 bits, 25-225, +-0.1 lambda/D, delay 2-3
  const std::string prefix = unique("lab_");
  EmulatorThread emulator(s, p, lockstep(prefix));
  BenchEnvironment bench(s, p, prefix);
  control::OpenLoop open;
  control::Integrator integrator(0.5);
  const control::Telemetry t_open = control::run_closed_loop(bench, open, 3, 400);
  const control::Telemetry t_int = control::run_closed_loop(bench, integrator, 3, 400);
  const control::Telemetry t_again = control::run_closed_loop(bench, integrator, 3, 400);
  const double rms_open = stats::rms(t_open.observation).total;
  const double rms_int = stats::rms(t_int.observation).total;
  EXPECT_GT(rms_open, 0.03);
  EXPECT_LT(rms_int, 0.5 * rms_open);
  // The same seed gives the same disturbance, delays and noise: the same frames, bit for bit.
  EXPECT_EQ(t_int.observation, t_again.observation);
  EXPECT_EQ(t_int.command, t_again.command);
  // The truth residual differs from the observation by the camera noise only.
  const double noise = stats::rms(t_int.observation - t_int.residual).total / std::sqrt(2.0);
  EXPECT_NEAR(noise, 0.002, 0.0005);
}

TEST_F(BenchEnvTest, StallPausesTheStepHoldsTheCorrectorAndWritesTheData) {
  const std::filesystem::path telemetry = dir_ / "telemetry";
  const config::Scenario s =
      lab_scenario(fmt::format("[bench]\ntimeout_s = 0.15\ntelemetry_dir = \"{}\"\n", telemetry.string()), 2, 200);
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("stall_");
  EmulatorOptions o = lockstep(prefix);
  o.stall_after = 40;  // 5 frames of reset, then 35 steps
  o.stall_s = 0.8;
  EmulatorThread emulator(s, p, o);
  BenchEnvironment bench(s, p, prefix);
  Stream command_seen = Stream::open(prefix + "cmd");

  std::vector<double> held;
  std::size_t rows_on_disk = 0;
  bench.on_stall([&](const BenchFaults& f) {
    EXPECT_TRUE(f.stalled);
    std::vector<double> c(2);
    command_seen.read(c);
    held = c;
    if (std::filesystem::exists(episode_file(telemetry, 1))) {
      rows_on_disk = static_cast<std::size_t>(io::read_fits(episode_file(telemetry, 1)).data.rows());
    }
  });
  control::Integrator integrator(0.4);
  Eigen::VectorXd obs = bench.reset(2), previous = Eigen::VectorXd::Zero(2), action(2);
  double longest_step_s = 0.0;
  std::size_t steps = 0;
  bool cut = false;
  while (steps < 100) {
    integrator.act(obs, previous, action);
    const auto start = std::chrono::steady_clock::now();
    const loop::Step& st = bench.step(action);
    longest_step_s =
        std::max(longest_step_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    ++steps;
    obs = st.observation;
    previous = st.applied;
    if (st.done) {
      cut = true;
      break;
    }
  }
  EXPECT_TRUE(cut);
  // 40 emulator frames: up to 6 for the reset (settling, the first frame), the rest steps, then the stall.
  EXPECT_GE(steps, 33u);
  EXPECT_LE(steps, 36u);
  EXPECT_GT(longest_step_s, 0.6);
  EXPECT_EQ(bench.faults().outages, 1u);
  EXPECT_GE(bench.faults().timeouts, 3u);
  EXPECT_FALSE(bench.faults().stalled);
  // The corrector held the last position the environment wrote (in SLM units).
  ASSERT_EQ(held.size(), 2u);
  const double units_per_rad = 1.0 / (units::kRadPerLambdaD * p.command_scale());
  EXPECT_NEAR(held[0], bench.current().correction[0] * units_per_rad, 1e-6);
  // The frames before the stall were on disk while it lasted; the whole cut episode is written at the next reset.
  EXPECT_EQ(rows_on_disk, steps);
  bench.reset(3);
  const io::CsvTable t = io::read_fits(episode_file(telemetry, 1));
  const auto n = static_cast<Eigen::Index>(steps);
  ASSERT_EQ(t.data.rows(), n + 1);
  EXPECT_EQ(t.data(n, kColStall), 1.0);
  EXPECT_EQ(t.data(n - 1, kColStall), 0.0);
}

TEST_F(BenchEnvTest, VanishedBenchIsReconnectedAndTheStepResumes) {
  const config::Scenario s = lab_scenario("[bench]\ntimeout_s = 0.1\n", 2, 200);
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("gone_");
  EmulatorOptions o = lockstep(prefix);
  o.frames = 20;  // then it exits and removes its streams
  auto first = std::make_unique<EmulatorThread>(s, p, o);
  BenchEnvironment bench(s, p, prefix);
  control::Integrator integrator(0.4);
  Eigen::VectorXd obs = bench.reset(4), previous = Eigen::VectorXd::Zero(2), action(2);
  std::unique_ptr<EmulatorThread> second;
  bench.on_stall([&](const BenchFaults& f) {
    if (f.timeouts == 3 && !second) {  // the first bench is gone: bring up a new one
      first->stop();
      second = std::make_unique<EmulatorThread>(s, p, lockstep(prefix));
    }
  });
  bool resumed = false;
  for (int k = 0; k < 100 && !resumed; ++k) {
    integrator.act(obs, previous, action);
    const loop::Step& st = bench.step(action);
    obs = st.observation;
    previous = st.applied;
    resumed = st.done;
  }
  ASSERT_TRUE(resumed);
  EXPECT_EQ(bench.faults().reconnects, 1u);
  // The new bench's command stream holds the position the environment had.
  std::vector<double> c(2);
  Stream::open(prefix + "cmd").read(c);
  EXPECT_NEAR(c[0], bench.current().correction[0] / (units::kRadPerLambdaD * p.command_scale()), 1e-6);
  // And the loop goes on.
  bench.reset(5);
  for (int k = 0; k < 10; ++k) EXPECT_FALSE(bench.step(Eigen::Vector2d::Zero()).done);
}

TEST_F(BenchEnvTest, GivesUpAfterTheLongestOutageAndConnectingFailsWithTheStreamNames) {
  const config::Scenario s = lab_scenario("[bench]\ntimeout_s = 0.05\nmax_outage_s = 0.2\nconnect_timeout_s = 0.1\n");
  const BenchParams p = parse_bench_params(s);
  try {
    BenchEnvironment nowhere(s, p, unique("none_"));
    ADD_FAILURE() << "connected to no bench";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(unique("none_") + "cog"), std::string::npos) << e.what();
  }
  const std::string prefix = unique("quit_");
  EmulatorOptions o = lockstep(prefix);
  o.frames = 12;
  o.keep_streams = true;  // a frozen bench: the files stay, nothing moves
  EmulatorThread emulator(s, p, o);
  BenchParams patient = p;
  patient.connect_timeout_s = 10.0;
  BenchEnvironment bench(s, patient, prefix);
  bench.reset(1);
  bool gave_up = false;
  for (int k = 0; k < 20 && !gave_up; ++k) {
    const loop::Step& st = bench.step(Eigen::Vector2d::Zero());
    gave_up = st.done && st.runaway;
  }
  EXPECT_TRUE(gave_up);
  EXPECT_EQ(bench.faults().gave_up, 1u);
}

TEST_F(BenchEnvTest, AStopRequestEndsTheWaitForAStalledBench) {
  // No max_outage_s: without the predicate the step would wait for the bench forever.
  const config::Scenario s = lab_scenario("[bench]\ntimeout_s = 0.05\n");
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("stop_");
  EmulatorOptions o = lockstep(prefix);
  o.frames = 12;
  o.keep_streams = true;  // a frozen bench
  EmulatorThread emulator(s, p, o);
  BenchEnvironment bench(s, p, prefix);
  int polls = 0;
  bench.stop_waiting_if([&polls] { return ++polls >= 3; });
  bench.reset(1);
  std::size_t frames = 0;
  bool done = false;
  Eigen::VectorXd last;
  for (int k = 0; k < 40 && !done; ++k) {
    last = bench.current().observation;
    const loop::Step& st = bench.step(Eigen::Vector2d::Zero());
    done = st.done;
    EXPECT_FALSE(st.runaway);
    if (!done) ++frames;
    else EXPECT_EQ(st.observation, last);  // the last observation again
  }
  EXPECT_TRUE(done);
  EXPECT_GT(frames, 0u);
  EXPECT_EQ(polls, 3);
  EXPECT_EQ(bench.faults().interrupted, 1u);
  EXPECT_EQ(bench.faults().gave_up, 0u);
  // The next reset on the dead bench gives up its settling and its episode request at the first timeout each.
  const auto timeouts = bench.faults().timeouts;
  bench.reset(2);
  EXPECT_LE(bench.faults().timeouts, timeouts + 2);
  EXPECT_EQ(bench.faults().interrupted, 3u);
}

TEST_F(BenchEnvTest, TelemetryHoldsEveryFrameAndReplaysAsTheDisturbance) {
  const std::filesystem::path telemetry = dir_ / "tel";
  const config::Scenario s =
      lab_scenario(ideal_bench(2, fmt::format("telemetry_dir = \"{}\"\n", telemetry.string())), 2, 150);
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("rec_");
  {
    EmulatorThread emulator(s, p, lockstep(prefix));
    BenchEnvironment bench(s, p, prefix);
    control::Integrator integrator(0.5);
    control::run_closed_loop(bench, integrator, 9, 300);  // two episodes
  }
  const std::filesystem::path file = episode_file(telemetry, 2);
  ASSERT_TRUE(std::filesystem::exists(episode_file(telemetry, 1)));
  ASSERT_TRUE(std::filesystem::exists(file));
  const io::CsvTable t = io::read_fits(file);
  ASSERT_EQ(t.columns, telemetry_column_names());
  ASSERT_EQ(t.data.rows(), 151);
  for (Eigen::Index k = 1; k < t.data.rows(); ++k) {
    EXPECT_EQ(t.data(k, kColFrame), static_cast<double>(k));
    EXPECT_GT(t.data(k, kColCnt0), t.data(k - 1, kColCnt0));
    EXPECT_GE(t.data(k, kColTime), t.data(k - 1, kColTime));
    // With the delay equal to loop.lag_frames the pseudo open loop is the true disturbance (to the SLM's steps).
    EXPECT_NEAR(t.data(k, kColPolX), t.data(k, kColTrueDistX), 3e-4) << k;
    EXPECT_NEAR(t.data(k, kColPolY), t.data(k, kColTrueDistY), 3e-4) << k;
    // The position follows the commands.
    EXPECT_NEAR(t.data(k, kColDmX), t.data(k - 1, kColDmX) + t.data(k - 1, kColCmdX), 1e-12);
  }
  // The replay source reads the x, y columns: offline data for the simulator.
  disturbance::ReplayParams rp;
  rp.file = file;
  rp.remove_mean = false;
  rp.random_start = false;
  disturbance::Replay replay(rp);
  ASSERT_EQ(replay.data().rows(), 151);
  EXPECT_DOUBLE_EQ(replay.data()(77, 0), t.data(77, kColPolX));
  EXPECT_DOUBLE_EQ(replay.data()(77, 1), t.data(77, kColPolY));

  // A later run recording into the same folder (a resumed training) numbers its episodes after those there.
  EXPECT_EQ(last_episode_index(telemetry), 2u);
  EXPECT_EQ(last_episode_index(dir_ / "no_such_folder"), 0u);
  {
    EmulatorThread emulator(s, p, lockstep(prefix));
    BenchEnvironment bench(s, p, prefix);
    control::Integrator integrator(0.5);
    control::run_closed_loop(bench, integrator, 10, 150);  // one episode, another seed
  }
  ASSERT_TRUE(std::filesystem::exists(episode_file(telemetry, 3)));
  EXPECT_EQ(last_episode_index(telemetry), 3u);
  EXPECT_EQ(io::read_fits(file).data, t.data);  // episode 2 as it was
}


TEST_F(BenchEnvTest, CommandStreamMayBeACacaoChannelAndRealTimeKeepsTheRate) {
  // Stream names from [bench]: the corrector on a DM channel named without the prefix, as cacao names them.
  const std::filesystem::path telemetry = dir_ / "rt";
  const config::Scenario s = lab_scenario(
      fmt::format("[bench]\ncommand_stream = \"dm07disp03\"\ntelemetry_dir = \"{}\"\n", telemetry.string()), 2, 60);
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("rt_");
  EmulatorOptions o;
  o.prefix = prefix;
  o.rate_hz = 100.0;  // real time, faster than the lab's 18 Hz
  EmulatorThread emulator(s, p, o);
  BenchEnvironment bench(s, p, prefix);
  EXPECT_TRUE(std::filesystem::exists(Stream::path_of("dm07disp03")));
  EXPECT_FALSE(std::filesystem::exists(Stream::path_of(prefix + "cmd")));
  control::Integrator integrator(0.4);
  const auto start = std::chrono::steady_clock::now();
  control::run_closed_loop(bench, integrator, 1, 60);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_GT(wall, 0.55);  // 60 frames and the reset's at 10 ms each
  bench.flush_telemetry();
  const io::CsvTable t = io::read_fits(episode_file(telemetry, 1));
  const double period = (t.data(60, kColTime) - t.data(0, kColTime)) / 60.0;
  EXPECT_NEAR(period, 0.01, 0.002);
  EXPECT_EQ(emulator.error(), "");
}


// A bench that died in the middle of a write leaves the stream's `write` flag set (and perhaps cnt0 moved): the
// environment must see a stall, not spin on a frame it can never read.
TEST_F(BenchEnvTest, ARunWithNoValidFrameIsAFailure) {
  // Streams that nothing writes (or that hold non-finite centres of gravity) gave "RMS 0.0000", exit 0.
  const config::Scenario s =
      lab_scenario("[bench]\ntimeout_s = 0.02\nmax_outage_s = 0.05\nsettle_frames = 0\ntruth_stream = \"\"\n"
                   "reset_stream = \"\"\n");
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("silent_");
  Stream cog = Stream::create({prefix + "cog", {2, 1}, DataType::f32});
  Stream cmd = Stream::create({prefix + "cmd", {2, 1}, DataType::f32});
  BenchEnvironment bench(s, p, prefix);
  bench.reset(1);
  for (int k = 0; k < 3; ++k) bench.step(Eigen::Vector2d::Zero());
  EXPECT_EQ(bench.faults().frames, 4u);
  EXPECT_EQ(bench.faults().valid_frames, 0u);
  try {
    require_valid_frames(bench.faults(), prefix);
    ADD_FAILURE() << "no error for a run without a valid frame";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--bench " + prefix + ": none of the 4 frames"), std::string::npos)
        << e.what();
  }
  // NaN centres of gravity (raw bytes: another program's writer; aorl's own stores NaN as 0) are frames, but not
  // valid ones; a real frame then makes the run valid.
  auto write_while = [&](float x, std::atomic<bool>& stop) {
    return std::thread([&cog, &stop, x] {
      const std::array<float, 2> frame{x, 0.0f};
      while (!stop) {
        cog.write_bytes(std::as_bytes(std::span(frame)));
        std::this_thread::sleep_for(5ms);
      }
    });
  };
  std::atomic<bool> stop_nan{false};
  std::thread nan_writer = write_while(std::nanf(""), stop_nan);
  for (int k = 0; k < 3; ++k) bench.step(Eigen::Vector2d::Zero());
  stop_nan = true;
  nan_writer.join();
  EXPECT_EQ(bench.faults().valid_frames, 0u);
  EXPECT_THROW(require_valid_frames(bench.faults(), prefix), Error);
  std::atomic<bool> stop_real{false};
  std::thread real_writer = write_while(0.01f, stop_real);
  for (int k = 0; k < 20 && bench.faults().valid_frames == 0; ++k) bench.step(Eigen::Vector2d::Zero());
  stop_real = true;
  real_writer.join();
  EXPECT_GE(bench.faults().valid_frames, 1u);
  EXPECT_NO_THROW(require_valid_frames(bench.faults(), prefix));
}

TEST_F(BenchEnvTest, WriterThatDiedInsideAWriteIsAStall) {
  const config::Scenario s =
      lab_scenario("[bench]\ntimeout_s = 0.05\nmax_outage_s = 0.3\nsettle_frames = 0\ntruth_stream = \"\"\n"
                   "reset_stream = \"\"\n");
  const BenchParams p = parse_bench_params(s);
  const std::string prefix = unique("dead_");
  Stream cog = Stream::create({prefix + "cog", {2, 1}, DataType::f32});
  Stream cmd = Stream::create({prefix + "cmd", {2, 1}, DataType::f32});
  BenchEnvironment bench(s, p, prefix);
  EXPECT_FALSE(bench.has_truth());
  std::thread frame([&] {
    std::this_thread::sleep_for(50ms);
    cog.write(std::vector<double>{0.01, 0.02});
  });
  bench.reset(1);
  frame.join();
  EXPECT_DOUBLE_EQ(bench.current().observation[0], static_cast<double>(0.01f));
  // Without truth the residual is the observation and the disturbance the pseudo open loop.
  EXPECT_EQ(bench.current().residual, bench.current().observation);
  {
    std::fstream f(Stream::path_of(prefix + "cog"), std::ios::in | std::ios::out | std::ios::binary);
    const std::uint8_t one = 1;
    const std::uint64_t cnt0 = 2;
    f.seekp(288);
    f.write(reinterpret_cast<const char*>(&one), 1);
    f.seekp(264);
    f.write(reinterpret_cast<const char*>(&cnt0), 8);
  }
  const auto start = std::chrono::steady_clock::now();
  const loop::Step& st = bench.step(Eigen::Vector2d::Zero());
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_TRUE(st.done);
  EXPECT_TRUE(st.runaway);
  EXPECT_EQ(bench.faults().gave_up, 1u);
  EXPECT_GE(bench.faults().timeouts, 2u);
  EXPECT_GT(waited, 0.25);
  EXPECT_LT(waited, 2.0);
}

}  // namespace
}  // namespace aorl::lab
