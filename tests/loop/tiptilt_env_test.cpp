#include "aorl/loop/tiptilt_env.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>
#include <numbers>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"

namespace aorl::loop {
namespace {

config::Scenario linear_scenario(int lag, std::vector<std::string> extra = {}) {
  std::vector<std::string> overrides{"sensor.model=linear", "loop.lag_frames=" + std::to_string(lag),
                                     "loop.action_limit_rad=1e9"};
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  return config::load_scenario("powerlaw", overrides);
}

// A constant disturbance of 1 lambda/D on x (a 0 Hz "vibration" at phase pi/2).
config::Scenario step_scenario(int lag, int frames) {
  config::Scenario s = config::parse_scenario(
      "[[disturbance.vibration]]\naxis = \"x\"\nfrequency_hz = 0.0\namplitude = 1.0\nphase_rad = 1.5707963267948966\n"
      "[sensor]\nmodel = \"linear\"\n[loop]\naction_limit_rad = 1e9\n",
      "step.toml", ".");
  s.loop.lag_frames = lag;
  s.loop.episode_length = frames;
  return s;
}

TEST(TipTiltEnvironment, CommandReachesTheCorrectorAfterTheLag) {
  for (int lag : {1, 2, 3, 5}) {
    config::Scenario s = step_scenario(lag, 50);
    TipTiltEnvironment env(s);
    env.reset(1);
    EXPECT_DOUBLE_EQ(env.current().residual[0], 1.0);
    Eigen::VectorXd impulse(2), zero = Eigen::VectorXd::Zero(2);
    impulse << 0.5, -0.25;
    // The command computed at frame 0 first moves the corrector at frame lag.
    for (int t = 0; t < 10; ++t) {
      const Step& step = env.step(t == 0 ? impulse : zero);
      const bool moved = t + 1 >= lag;
      EXPECT_DOUBLE_EQ(step.correction[0], moved ? 0.5 : 0.0) << "lag " << lag << " frame " << t + 1;
      EXPECT_DOUBLE_EQ(step.correction[1], moved ? -0.25 : 0.0);
      EXPECT_DOUBLE_EQ(step.residual[0], 1.0 - (moved ? units::rad_to_lambda_d(0.5) : 0.0));
    }
  }
}

TEST(TipTiltEnvironment, LagJitterDrawsEachCommandsLagAndNeverGoesBack) {
  // Increments of 1 each frame make the commanded position P_k = k + 1, so the corrector tells which command it shows.
  for (const auto& [lag, jitter] : {std::pair{2, 1}, std::pair{3, 2}}) {
    config::Scenario s = step_scenario(lag, 3000);
    s.loop.lag_jitter_frames = jitter;
    TipTiltEnvironment env(s);
    env.reset(3);
    std::map<int, int> ages;
    double last = 0.0;
    const Eigen::VectorXd one = Eigen::VectorXd::Ones(2);
    for (int t = 1; t <= 3000; ++t) {
      const double shown = env.step(one).correction[0];  // P_k with k = shown - 1, 0 before the first command
      EXPECT_GE(shown, last) << "frame " << t;
      last = shown;
      if (t > lag + jitter) ++ages[t - static_cast<int>(shown - 1.0)];
    }
    // Every age from tau to tau + J occurs, none other. Age tau has probability 1/(J+1) (the newest command
    // came early).
    ASSERT_EQ(ages.size(), static_cast<std::size_t>(jitter + 1)) << "lag " << lag;
    EXPECT_EQ(ages.begin()->first, lag);
    EXPECT_EQ(ages.rbegin()->first, lag + jitter);
    EXPECT_NEAR(ages[lag] / 3000.0, 1.0 / (jitter + 1), 0.04) << "lag " << lag;
  }
}

TEST(TipTiltEnvironment, WithoutJitterTheCorrectorFollowsTheFixedLagRecursion) {
  // DM_t = clip(DM_{t-1} + a_{t-tau}, +-stroke), computed here on its own, with the stroke limit hit now and then; a
  // jitter of 1 on the same seed is another loop.
  config::Scenario s = linear_scenario(3, {"loop.stroke_limit_rad=0.9"});
  config::Scenario jittered = s;
  jittered.loop.lag_jitter_frames = 1;
  TipTiltEnvironment env(s), other(jittered);
  env.reset(9);
  other.reset(9);
  const double g = 0.5 * units::kRadPerLambdaD;
  std::vector<Eigen::VectorXd> sent;
  Eigen::VectorXd dm = Eigen::VectorXd::Zero(2);
  int clipped_frames = 0;
  double differs = 0.0;
  for (int t = 0; t < 500; ++t) {
    sent.push_back(g * env.current().observation);
    const Step& step = env.step(sent.back());
    bool clipped = false;
    if (t + 1 >= 3) {
      dm += sent[static_cast<std::size_t>(t + 1 - 3)];
      for (Eigen::Index i = 0; i < 2; ++i) {
        clipped = clipped || std::abs(dm[i]) > 0.9;
        dm[i] = std::clamp(dm[i], -0.9, 0.9);
      }
    }
    ASSERT_EQ(step.correction, dm) << "frame " << t + 1;
    EXPECT_EQ(step.runaway, clipped) << "frame " << t + 1;
    clipped_frames += clipped;
    differs = std::max(differs, std::abs(other.step(g * other.current().observation).residual[0] - step.residual[0]));
  }
  EXPECT_GT(clipped_frames, 0);
  EXPECT_GT(differs, 1e-3);
}

TEST(TipTiltEnvironment, ActionsAreClippedAndStrokeLimited) {
  config::Scenario s = step_scenario(1, 50);
  s.loop.action_limit_rad = 0.1;
  s.loop.stroke_limit_rad = 0.25;
  TipTiltEnvironment env(s);
  env.reset(1);
  Eigen::VectorXd big = Eigen::VectorXd::Constant(2, 5.0);
  const Step& a = env.step(big);
  EXPECT_DOUBLE_EQ(a.applied[0], 0.1);
  EXPECT_DOUBLE_EQ(a.correction[0], 0.1);
  EXPECT_FALSE(a.runaway);
  env.step(big);
  const Step& c = env.step(big);
  EXPECT_DOUBLE_EQ(c.correction[0], 0.25);
  EXPECT_TRUE(c.runaway);
  Eigen::VectorXd nan = Eigen::VectorXd::Constant(2, std::nan(""));
  EXPECT_DOUBLE_EQ(env.step(nan).applied[0], 0.0);
}

TEST(TipTiltEnvironment, EpisodeEndsAfterEpisodeLength) {
  TipTiltEnvironment env(step_scenario(3, 7));
  env.reset(3);
  Eigen::VectorXd zero = Eigen::VectorXd::Zero(2);
  for (int t = 0; t < 6; ++t) EXPECT_FALSE(env.step(zero).done);
  EXPECT_TRUE(env.step(zero).done);
}

// The closed loop with an integrator is stable exactly below g_max = 2 sin(pi / (2 (2 lag - 1))).
TEST(TipTiltEnvironment, IntegratorStabilityLimitMatchesTheory) {
  for (int lag : {1, 2, 3, 4}) {
    const double limit = 2.0 * std::sin(std::numbers::pi / (2.0 * (2.0 * lag - 1.0)));
    const int frames = 4000;
    for (double factor : {0.97, 1.03}) {
      TipTiltEnvironment env(step_scenario(lag, frames));
      control::Integrator integrator(limit * factor);
      const control::Telemetry t = control::run_closed_loop(env, integrator, 1, frames);
      const double late = t.residual.col(0).tail(200).cwiseAbs().maxCoeff();
      if (factor < 1.0) {
        EXPECT_LT(late, 1e-3) << "lag " << lag << " gain " << limit * factor;
      } else {
        EXPECT_GT(late, 10.0) << "lag " << lag << " gain " << limit * factor;
      }
    }
  }
}

// The simulated rejection of a sinusoid equals |E(f)| of the integrator's rejection transfer function.
TEST(TipTiltEnvironment, SimulatedRejectionEqualsTransferFunction) {
  const int lag = 3;
  const double gain = 0.4;
  for (double f : {5.0, 20.0, 45.0, 80.0, 130.0}) {
    config::Scenario s = config::parse_scenario(
        fmt::format("[[disturbance.vibration]]\naxis = \"x\"\nfrequency_hz = {}\namplitude = 1.0\n"
                    "[sensor]\nmodel = \"linear\"\n[loop]\naction_limit_rad = 1e9\nlag_frames = {}\n",
                    f, lag),
        "sine.toml", ".");
    const int frames = 20000;
    s.loop.episode_length = frames;
    TipTiltEnvironment env(s);
    control::Integrator integrator(gain);
    const control::Telemetry t = control::run_closed_loop(env, integrator, 7, frames);
    const double out = std::sqrt(t.residual.col(0).tail(16000).squaredNorm() / 16000.0);
    const double in = std::sqrt(t.disturbance.col(0).tail(16000).squaredNorm() / 16000.0);
    const double expected = std::abs(stats::integrator_rejection(f, gain, lag, s.loop.rate_hz));
    EXPECT_NEAR(out / in, expected, 0.01 * expected) << f << " Hz";
  }
}

TEST(TipTiltEnvironment, SameSeedGivesBitIdenticalTelemetry) {
  const config::Scenario s =
      config::load_scenario("vibrations", {"sensor.noise_rms=0.05", "disturbance.power_law.rms=0.3"});
  auto run = [&](std::uint64_t seed) {
    TipTiltEnvironment env(s);
    control::Integrator integrator(0.3);
    return control::run_closed_loop(env, integrator, seed, 1200);  // spans three episodes
  };
  const control::Telemetry a = run(11), b = run(11), c = run(12);
  EXPECT_TRUE(a.residual == b.residual);
  EXPECT_TRUE(a.observation == b.observation);
  EXPECT_TRUE(a.command == b.command);
  EXPECT_FALSE(a.residual == c.residual);
  // Sensor noise is its own stream: removing it leaves the disturbance realization unchanged.
  TipTiltEnvironment quiet(config::load_scenario("vibrations", {"disturbance.power_law.rms=0.3"}));
  control::OpenLoop none;
  const control::Telemetry d = control::run_closed_loop(quiet, none, 11, 400);
  EXPECT_TRUE(d.disturbance == a.disturbance.topRows(400));
}

TEST(TipTiltEnvironment, OpticsObservationFollowsTheResidual) {
  TipTiltEnvironment env(config::load_scenario("vibrations"));
  env.reset(5);
  Eigen::VectorXd zero = Eigen::VectorXd::Zero(2);
  for (int t = 0; t < 50; ++t) {
    const Step& s = env.step(zero);
    // COG gain 0.99 and a bias of -0.002 lambda/D (hcipy, q = 2, field +-16 lambda/D).
    EXPECT_NEAR(s.observation[0], s.residual[0], 0.02);
    EXPECT_NEAR(s.observation[1], s.residual[1], 0.02);
    EXPECT_DOUBLE_EQ(s.reward, -s.observation.squaredNorm() / 16.0);
  }
}

}  // namespace
}  // namespace aorl::loop
