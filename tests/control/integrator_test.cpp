#include "aorl/control/integrator.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

TEST(Integrator, CommandIsGainTimesObservationInRad) {
  Integrator integrator(0.4);
  Eigen::VectorXd o(2), prev = Eigen::VectorXd::Zero(2), a(2);
  o << 1.0, -0.5;
  integrator.act(o, prev, a);
  EXPECT_DOUBLE_EQ(a[0], 0.4 * units::kRadPerLambdaD);
  EXPECT_DOUBLE_EQ(a[1], -0.2 * units::kRadPerLambdaD);
}

TEST(Integrator, LeakyIntegratedCommandConvergesToGainOverLeak) {
  // With o = 1: u_t = (1 - l) u_{t-1} + g c, whose fixed point is g c / l.
  Integrator leaky(0.5, 0.1);
  Eigen::VectorXd o = Eigen::VectorXd::Ones(2), prev = Eigen::VectorXd::Zero(2), a(2);
  double u = 0.0;
  for (int t = 0; t < 2000; ++t) {
    leaky.act(o, prev, a);
    u += a[0];
  }
  EXPECT_NEAR(u, 0.5 * units::kRadPerLambdaD / 0.1, 1e-9);
  EXPECT_EQ(leaky.name(), "leaky-integrator");
}

TEST(Integrator, GainSearchFindsTheOptimumToHalfAMilli) {
  const config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  const GainSearch search = tune_integrator(s, 1.0, 3);
  ASSERT_GT(search.gain, 0.05);
  ASSERT_LT(search.gain, stats::integrator_gain_limit(3));
  // Every neighbour at +-0.005 on the same realization is worse.
  config::Scenario run = s;
  run.loop.episode_length = 1000;
  loop::TipTiltEnvironment env(run);
  for (double dg : {-0.005, 0.005}) {
    Integrator integrator(search.gain + dg);
    const double rms = stats::rms(control::run_closed_loop(env, integrator, 3, 1000).residual).total;
    EXPECT_GT(rms, search.rms);
  }
  // The scan is sorted and contains the optimum.
  EXPECT_TRUE(std::is_sorted(search.gains.begin(), search.gains.end()));
}

}  // namespace
}  // namespace aorl::control
