// The emulated bench's physics: SLM quantization, window and response, the varying delay, the camera noise, and the
// disturbance shared with the simulator.

#include "aorl/lab/bench_physics.hpp"

#include <cmath>
#include <map>
#include <vector>

#include <gtest/gtest.h>

#include "aorl/core/error.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::lab {
namespace {

config::Scenario quiet_scenario(const std::string& extra = "") {
  return config::parse_scenario(
      "[loop]\nrate_hz = 18.0\nlag_frames = 2\nepisode_length = 500\n[sensor]\nmodel = \"linear\"\n"
      "[[disturbance.vibration]]\naxis = \"x\"\nfrequency_hz = 0.5\namplitude = 0.05\n" + extra,
      "physics.toml", ".");
}

TEST(SlmModel, ResponseSpansTheWindowAndFlattensOutsideIt) {
  SlmParams p;
  const SlmModel slm(p);
  EXPECT_DOUBLE_EQ(slm.phase(25), -1.0);
  EXPECT_DOUBLE_EQ(slm.phase(225), 1.0);
  EXPECT_DOUBLE_EQ(slm.phase(125), 0.0);
  // Monotonic, steeper at the window's edges than in its middle (the cubic bend), much flatter beyond it.
  for (int v = 1; v < 256; ++v) EXPECT_GT(slm.phase(v), slm.phase(v - 1)) << v;
  const double middle = slm.phase(126) - slm.phase(125);
  const double edge = slm.phase(225) - slm.phase(224);
  const double outside = slm.phase(250) - slm.phase(249);
  EXPECT_GT(edge, middle);
  EXPECT_LT(outside, 0.2 * edge);
  // Gray levels are integers clipped to the window.
  EXPECT_EQ(slm.level(0.0), 125);
  EXPECT_EQ(slm.level(0.004), 125);
  EXPECT_EQ(slm.level(0.006), 126);
  EXPECT_EQ(slm.level(5.0), 225);
  EXPECT_EQ(slm.level(-5.0), 25);
}

TEST(SlmModel, ShiftIsLinearUpToQuantizationAndSaturatesAtTheWindow) {
  SlmParams p;
  p.nonlinearity = 0.0;
  const SlmModel slm(p);
  bool clipped = false;
  // Within the window the PSF follows the ramp to a fraction of the 8-bit step (0.1 lambda/D / 100 levels).
  const double step = p.range_lambda_d / 100.0;
  for (double w : {-0.9, -0.37, 0.05, 0.21, 0.5, 0.83}) {
    const Eigen::Vector2d s = slm.shift_lambda_d(w, 0.3 * w, clipped);
    EXPECT_FALSE(clipped) << w;
    EXPECT_NEAR(s[0], w * p.range_lambda_d, step) << w;
    EXPECT_NEAR(s[1], 0.3 * w * p.range_lambda_d, step) << w;
  }
  // A ramp below half a gray level at the pupil edge does not move the PSF at all.
  EXPECT_EQ(slm.shift_lambda_d(0.004, 0.0, clipped)[0], 0.0);
  // Beyond the window the ramp is clipped and the frame flagged. The clipped ramp's mean gradient still grows a little
  // (towards a phase step across the pupil, 4/pi of the range), then saturates.
  const double at_one = slm.shift_lambda_d(1.0, 0.0, clipped)[0];
  EXPECT_NEAR(at_one, p.range_lambda_d, step);
  const double at_three = slm.shift_lambda_d(3.0, 0.0, clipped)[0];
  EXPECT_TRUE(clipped);
  const double at_fifty = slm.shift_lambda_d(50.0, 0.0, clipped)[0];
  EXPECT_GT(at_three, at_one);
  EXPECT_LT(at_fifty, 4.0 / M_PI * p.range_lambda_d + step);
  EXPECT_GT(at_fifty, 1.2 * p.range_lambda_d);
}

TEST(SlmModel, NonlinearityBendsTheCalibrationCurve) {
  // A fine SLM (16 bits) so that quantization does not hide the curve.
  SlmParams linear;
  linear.levels = 65536;
  linear.window_min = 1;
  linear.window_max = 65535;
  linear.nonlinearity = 0.0;
  SlmParams bent = linear;
  bent.nonlinearity = 0.2;
  bool clipped = false;
  auto gain = [&](const SlmParams& p, double w) {
    return SlmModel(p).shift_lambda_d(w, 0.0, clipped)[0] / (w * p.range_lambda_d);
  };
  EXPECT_NEAR(gain(linear, 0.1), 1.0, 1e-3);
  EXPECT_NEAR(gain(linear, 0.9), 1.0, 1e-3);
  // (u + e u^3) / (1 + e): the small-signal gain is 1 / (1 + e), and it rises towards the window's edge.
  EXPECT_NEAR(gain(bent, 0.02), 1.0 / 1.2, 2e-3);
  EXPECT_GT(gain(bent, 0.9), gain(bent, 0.5) + 0.03);
  EXPECT_GT(gain(bent, 0.5), gain(bent, 0.1) + 0.01);
}

TEST(BenchPhysics, DelayIsDrawnBetweenTwoAndThreeFrames) {
  const config::Scenario s = quiet_scenario();
  BenchParams p;
  BenchPhysics bench(s, p);
  bench.reset(7);
  std::map<int, int> seen;
  Eigen::Vector2d command(0.0, 0.0);
  // Send a new command every 6 frames and measure when it shows.
  for (int trial = 0; trial < 400; ++trial) {
    command[0] = 0.01 * (trial % 2 ? 1 : -1);
    const std::uint64_t sent_after = bench.current().frame;  // computed from this frame
    bench.advance(command, true);
    int shown_at = -1;
    if (bench.current().correction[0] == command[0]) shown_at = static_cast<int>(bench.current().frame);
    for (int k = 0; k < 5 && shown_at < 0; ++k) {
      bench.advance(command, false);
      if (bench.current().correction[0] == command[0]) shown_at = static_cast<int>(bench.current().frame);
    }
    ASSERT_GE(shown_at, 0);
    ++seen[shown_at - static_cast<int>(sent_after)];
    for (int k = 0; k < 3; ++k) bench.advance(command, false);
  }
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_GT(seen[2], 150);
  EXPECT_GT(seen[3], 150);
}

TEST(VaryingDelay, DrawsEveryCommandOrHoldsADelayForTheMeanDwell) {
  // Dwell 1: one uniform_int per command, exactly: the same numbers as drawing from the stream directly.
  Rng b(11);
  VaryingDelay every(2, 3, 1.0);
  every.restart(Rng(11));
  for (int k = 0; k < 1000; ++k) ASSERT_EQ(every.next(), uniform_int(b, 2, 3)) << k;
  // Dwell M: a new draw with probability 1/M, which repeats the delay half the time on [2, 3], so runs of one delay
  // last 2M commands on average; both delays equally often.
  VaryingDelay held(2, 3, 10.0);
  held.restart(Rng(12));
  constexpr int kCommands = 200000;
  int changes = 0, long_delays = 0, previous = held.next();
  for (int k = 1; k < kCommands; ++k) {
    const int d = held.next();
    ASSERT_TRUE(d == 2 || d == 3) << d;
    changes += d != previous;
    long_delays += d == 3;
    previous = d;
  }
  EXPECT_NEAR(static_cast<double>(kCommands) / changes, 20.0, 1.0);
  EXPECT_NEAR(static_cast<double>(long_delays) / kCommands, 0.5, 0.03);
  // restart(): the next command draws from the new stream without the keep-or-draw number, and the one after it takes
  // the keep-or-draw number next.
  Rng d(13);
  held.restart(Rng(13));
  const int first = held.next();
  EXPECT_EQ(first, uniform_int(d, 2, 3));
  const bool keep = uniform(d, 0.0, 1.0) >= 0.1;
  const int expected_second = keep ? first : uniform_int(d, 2, 3);
  EXPECT_EQ(held.next(), expected_second);
  // The same stream gives the same delays again.
  held.restart(Rng(14));
  std::vector<int> first_run(100), second_run(100);
  for (int& v : first_run) v = held.next();
  held.restart(Rng(14));
  for (int& v : second_run) v = held.next();
  EXPECT_EQ(first_run, second_run);
}

// loop.lag_jitter_frames = 1 on a lag of 2 is the bench's 2-3 frame delay: with one seed, the same delays and so the
// same command on display every frame, for delays drawn at every command (dwell 1) or held (dwell 8, the simulator's
// loop.lag_jitter_dwell_frames and the bench's delay.dwell_frames). Commanded positions 1, 2, 3, ... tell which
// command is shown.
class SameDelays : public ::testing::TestWithParam<double> {};

TEST_P(SameDelays, SimulatorWithLagJitterShowsTheSameCommandsAsTheBench) {
  const double dwell = GetParam();
  config::Scenario s = quiet_scenario();
  s.loop.lag_jitter_frames = 1;
  s.loop.lag_jitter_dwell_frames = dwell;
  s.loop.action_limit_rad = 10.0;
  constexpr int kFrames = 2000;
  s.loop.episode_length = kFrames;
  BenchParams p;
  p.delay.dwell_frames = dwell;
  BenchPhysics bench(s, p);
  loop::TipTiltEnvironment sim(s);
  bench.reset(5);
  sim.reset(5);
  bench.advance({0.0, 0.0}, false);  // frame 0: no command computed yet
  int long_delays = 0, changes = 0, previous = 0;
  for (int k = 1; k < kFrames; ++k) {
    // The command computed from frame k - 1 is position k; the simulator integrates increments of 1.
    const BenchFrame& f = bench.advance({static_cast<double>(k), 0.0}, true);
    const loop::Step& step = sim.step(Eigen::Vector2d(1.0, 0.0));
    ASSERT_EQ(step.correction[0], f.correction[0]) << "frame " << k;
    long_delays += f.delay_frames == 3;
    changes += k > 1 && f.delay_frames != previous;
    previous = f.delay_frames;
  }
  EXPECT_NEAR(long_delays, kFrames / 2, kFrames / 10);
  // The delay changes at half the draws: every other command with dwell 1, every 16th on average with dwell 8.
  EXPECT_NEAR(changes, kFrames / (2.0 * dwell), kFrames / (6.0 * dwell));
}

INSTANTIATE_TEST_SUITE_P(Dwell, SameDelays, ::testing::Values(1.0, 8.0));

TEST(BenchPhysics, DisturbanceIsTheSimulatorsRealizationAndNoiseHasItsRms) {
  const config::Scenario s = quiet_scenario();  // no sensor noise
  config::Scenario noisy = s;
  noisy.sensor.noise_rms = 0.003;
  BenchParams p;
  BenchPhysics bench(s, p);
  BenchPhysics noisy_bench(noisy, p);
  loop::TipTiltEnvironment sim(s);
  bench.reset(11);
  noisy_bench.reset(11);
  sim.reset(11);
  double sum2 = 0.0;
  const int n = 400;
  for (int k = 0; k < n; ++k) {
    const BenchFrame& f = bench.advance({0.0, 0.0}, false);
    const BenchFrame& g = noisy_bench.advance({0.0, 0.0}, false);
    EXPECT_DOUBLE_EQ(f.disturbance[0], sim.current().disturbance[0]) << k;
    EXPECT_EQ(f.shift, g.shift);
    sum2 += (g.observation - g.shift).squaredNorm();
    sim.step(Eigen::Vector2d::Zero());
  }
  EXPECT_NEAR(std::sqrt(sum2 / (2 * n)), 0.003, 0.0004);
}

TEST(BenchPhysics, LiquidCrystalResponseLagsTheRamp) {
  config::Scenario s = quiet_scenario();
  s.disturbance.vibration.clear();
  BenchParams p;
  p.slm.response = 0.5;
  p.slm.nonlinearity = 0.0;
  p.delay.min_frames = p.delay.max_frames = 1;
  BenchPhysics bench(s, p);
  bench.reset(1);
  // A command of -0.05 lambda/D (the SLM then shows +0.05) reaches half, then three quarters of its shift.
  const BenchFrame& a = bench.advance({-0.05, 0.0}, true);
  EXPECT_NEAR(a.shift[0], 0.025, 0.002);
  const BenchFrame& b = bench.advance({-0.05, 0.0}, false);
  EXPECT_NEAR(b.shift[0], 0.0375, 0.002);
}

TEST(BenchConfig, UnknownKeysAndBadValuesNameTheKey) {
  auto load = [](const std::string& bench) {
    return parse_bench_params(config::parse_scenario(bench, "bench.toml", "."));
  };
  EXPECT_EQ(load("").slm.window_min, 25);
  const BenchParams p =
      load("[bench]\ntimeout_s = 0.5\n[bench.delay]\nmin_frames = 1\nmax_frames = 4\ndwell_frames = 30\n");
  EXPECT_EQ(p.timeout_s, 0.5);
  EXPECT_EQ(p.delay.max_frames, 4);
  EXPECT_EQ(p.delay.dwell_frames, 30.0);
  for (const auto& [text, key] : std::vector<std::pair<std::string, std::string>>{
           {"[bench]\ntimeuot_s = 1.0\n", "bench.timeuot_s"},
           {"[bench.slm]\nlevels = 1\n", "bench.slm.levels"},
           {"[bench.slm]\nwindow_min = 230\n", "bench.slm.window_max"},
           {"[bench.delay]\nmin_frames = 3\nmax_frames = 2\n", "bench.delay.max_frames"},
           {"[bench.delay]\ndwell_frames = 0.5\n", "bench.delay.dwell_frames"},
           {"[bench]\ncog_stream = 3\n", "bench.cog_stream"},
           {"[bench.camera]\nfoo = 1\n", "bench.camera.foo"}}) {
    try {
      load(text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  // The resolved table loads back to the same values.
  const std::string toml = bench_params_toml(p);
  const BenchParams again = load(toml);
  EXPECT_EQ(again.delay.min_frames, 1);
  EXPECT_EQ(again.delay.dwell_frames, 30.0);
  EXPECT_EQ(again.timeout_s, 0.5);
  EXPECT_NE(describe_bench_keys().find("bench.slm.window_min = 25"), std::string::npos);
  EXPECT_EQ(stream_name("{prefix}cog", "lab_"), "lab_cog");
  EXPECT_EQ(stream_name("dm00disp03", "lab_"), "dm00disp03");
}

}  // namespace
}  // namespace aorl::lab
