#include "aorl/rl/toy_environment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"

namespace aorl::rl {
namespace {

ToyEnvironmentParams no_disturbance(int lag) {
  ToyEnvironmentParams p;
  p.axes = 2;
  p.lag_frames = lag;
  p.episode_length = 10;
  p.vibrations.clear();
  return p;
}

TEST(ToyEnvironment, ActionReachesTheCorrectorAfterTheLag) {
  for (int lag : {1, 2, 3}) {
    ToyEnvironment env(no_disturbance(lag));
    env.reset(1);
    // A single command of 0.5 rad on x at t = 0 shows in the residual first at frame lag: DM_t = DM_{t-1} + a_{t-lag}.
    Eigen::VectorXd a(2);
    for (int t = 0; t < 6; ++t) {
      a << (t == 0 ? 0.5 : 0.0), 0.0;
      const auto& s = env.step(a);
      const double expected = (t + 1 >= lag) ? -0.5 / units::kRadPerLambdaD : 0.0;
      EXPECT_NEAR(s.residual[0], expected, 1e-12) << "lag " << lag << " frame " << t + 1;
      EXPECT_NEAR(s.observation[0], expected, 1e-12);
      EXPECT_NEAR(s.reward, -expected * expected / 16.0, 1e-12);
    }
  }
}

TEST(ToyEnvironment, IntegratorStabilityLimitAtLagOne) {
  // With lag 1 the integrator o_{t+1} = (1 - g) o_t is stable for g < 2: a step disturbance decays for g = 1.9 and
  // grows for g = 2.1.
  auto p = no_disturbance(1);
  p.episode_length = 60;
  p.vibrations = {{0, 0.0, 0.0}};
  p.action_limit_rad = 100.0;  // no clipping, so the loop stays linear
  for (double g : {1.9, 2.1}) {
    ToyEnvironment env(p);
    env.reset(0);
    Eigen::VectorXd a(2);
    a << 0.1 * units::kRadPerLambdaD, 0.0;  // a kick of 0.1 lambda/D
    Eigen::VectorXd o = env.step(a).observation;
    double last = 0.0;
    for (int t = 0; t < 40; ++t) {
      a = g * units::kRadPerLambdaD * o;
      o = env.step(a).observation;
      last = std::abs(o[0]);
    }
    if (g < 2.0) {
      EXPECT_LT(last, 1e-2);
    } else {
      EXPECT_GT(last, 0.1);
    }
  }
}

TEST(ToyEnvironment, VibrationIsDeterministicPerSeedAndEpisodeEnds) {
  ToyEnvironmentParams p;
  p.episode_length = 5;
  ToyEnvironment a(p), b(p);
  const auto oa = a.reset(3), ob = b.reset(3);
  EXPECT_EQ(oa, ob);
  Eigen::VectorXd zero = Eigen::VectorXd::Zero(2);
  for (int t = 0; t < 5; ++t) {
    const auto& sa = a.step(zero);
    const auto sb = b.step(zero);
    EXPECT_EQ(sa.observation, sb.observation);
    EXPECT_NEAR(std::abs(sa.disturbance[0]), std::abs(sa.residual[0]), 1e-15);
    EXPECT_LE(std::abs(sa.disturbance[0]), 0.5);
    EXPECT_EQ(sa.disturbance[1], 0.0);
    EXPECT_EQ(sa.done, t == 4);
  }
  ToyEnvironment c(p);
  EXPECT_NE(c.reset(4)[0], oa[0]);
}

TEST(ToyEnvironment, RunawayAndClipping) {
  auto p = no_disturbance(1);
  p.runaway_lambda_d = 1.0;
  ToyEnvironment env(p);
  env.reset(0);
  Eigen::VectorXd a(2);
  a << 5.0, -0.2;
  const auto& s = env.step(a);
  EXPECT_EQ(s.applied[0], 1.0);  // clipped to the action limit
  EXPECT_EQ(s.applied[1], -0.2);
  EXPECT_FALSE(s.runaway);       // 1 rad = 0.64 lambda/D
  env.step(a);
  EXPECT_TRUE(env.current().runaway);
  EXPECT_THROW(ToyEnvironment(no_disturbance(0)), Error);
}

}  // namespace
}  // namespace aorl::rl
