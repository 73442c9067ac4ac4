#include "aorl/control/residual_env.hpp"

#include <gtest/gtest.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::loop {
namespace {

using control::ResidualEnvironment;
using control::run_closed_loop;
using control::Telemetry;

TEST(ResidualEnvironment, AZeroCorrectionIsTheBaseControllerAlone) {
  // (a limit the commands never reach, so that the telemetry's clipped commands are the base's)
  config::Scenario s = config::load_scenario("powerlaw", {"loop.action_limit_rad=10"});
  s.loop.episode_length = 400;
  control::PredictiveController base = control::fit_predictive(s, 4.0, 7, {32, 1e-6, true});
  control::PredictiveController same = base;
  TipTiltEnvironment alone_env(s), inner(s);
  const Telemetry alone = run_closed_loop(alone_env, same, 3, 400);
  ResidualEnvironment env(inner, base);
  ASSERT_EQ(env.observation_size(), 4U);
  ASSERT_EQ(env.action_size(), 2U);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(2);
  Eigen::VectorXd observation = env.reset(3);
  for (Eigen::Index t = 0; t < 400; ++t) {
    // (o_t, b_t): the loop's observation and the base's command for it.
    ASSERT_EQ(observation.head(2), alone.observation.row(t).transpose()) << t;
    ASSERT_EQ(observation.tail(2), alone.command.row(t).transpose()) << t;
    ASSERT_EQ(env.current().residual, alone.residual.row(t).transpose()) << t;
    const Step& step = env.step(zero);
    EXPECT_EQ(step.applied, zero) << t;
    observation = step.observation;
  }
  EXPECT_GT(alone.command.cwiseAbs().maxCoeff(), 1e-3);
}

TEST(ResidualEnvironment, ACorrectionAddsToTheBaseCommandAndTheBaseSeesTheAppliedTotal) {
  config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear", "loop.lag_frames=2",
                                                           "loop.action_limit_rad=0.5"});
  s.loop.episode_length = 50;
  control::Integrator base(0.4), twin(0.4);
  TipTiltEnvironment inner(s), reference(s);
  ResidualEnvironment env(inner, base);
  Eigen::VectorXd observation = env.reset(9);
  Eigen::VectorXd o = reference.reset(9), previous = Eigen::VectorXd::Zero(2), b(2), total(2);
  Eigen::VectorXd correction(2);
  correction << 0.3, -0.7;  // the second pushes the total past the 0.5 rad limit
  bool clipped = false;
  for (int t = 0; t < 20; ++t) {
    twin.act(o, previous, b);
    ASSERT_EQ(observation.tail(2), b) << t;
    total = b + correction;
    const Step& expected = reference.step(total);
    const Step& step = env.step(correction);
    EXPECT_EQ(step.correction, expected.correction) << t;
    EXPECT_EQ(step.residual, expected.residual) << t;
    // The applied correction: the clipped total less the base's command.
    EXPECT_EQ(step.applied, expected.applied - b) << t;
    clipped = clipped || (expected.applied - total).cwiseAbs().maxCoeff() > 0.0;
    previous = expected.applied;
    o = expected.observation;
    observation = step.observation;
  }
  EXPECT_TRUE(clipped);
}

}  // namespace
}  // namespace aorl::loop
