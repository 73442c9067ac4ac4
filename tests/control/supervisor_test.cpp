#include "aorl/control/supervisor.hpp"

#include <vector>

#include <gtest/gtest.h>

#include "aorl/config/scenario.hpp"
#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

// Returns a constant command and records what it was shown.
class Recorder final : public Controller {
 public:
  explicit Recorder(double command) : command_(command) {}
  std::string name() const override { return "recorder"; }
  void reset() override { ++resets; }
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override {
    observations.push_back(observation[0]);
    previous_commands.push_back(previous[0]);
    action.setConstant(command_);
  }
  std::vector<double> observations, previous_commands;
  int resets = 0;

 private:
  double command_;
};

TEST(Supervisor, FallbackTakesOverOutOfRangeAndHandsBackAfterTheCalmFrames) {
  Recorder primary(1.0), fallback(-1.0);
  Supervisor supervisor(primary, fallback, {0.5, 3});
  Eigen::VectorXd o(2), prev = Eigen::VectorXd::Zero(2), a(2);
  // |o_x| per frame: in, out (takeover), in, in, in (hand back at the third calm frame), in, out on y only.
  const std::vector<std::pair<double, double>> frames{{0.1, 0}, {0.9, 0}, {0.2, 0}, {0.2, 0},
                                                      {0.2, 0}, {0.2, 0}, {0.0, -0.6}};
  const std::vector<double> expected{1, -1, -1, -1, 1, 1, -1};
  for (std::size_t t = 0; t < frames.size(); ++t) {
    o << frames[t].first, frames[t].second;
    prev.setConstant(static_cast<double>(t));
    supervisor.act(o, prev, a);
    EXPECT_EQ(a[0], expected[t]) << "frame " << t;
    EXPECT_EQ(a[1], expected[t]) << "frame " << t;
  }
  EXPECT_EQ(supervisor.counters().frames, 7u);
  EXPECT_EQ(supervisor.counters().fallback_frames, 4u);
  EXPECT_EQ(supervisor.counters().takeovers, 2u);
  EXPECT_TRUE(supervisor.engaged());
  // Both controllers saw every frame, with the applied previous command.
  ASSERT_EQ(primary.observations.size(), frames.size());
  ASSERT_EQ(fallback.observations.size(), frames.size());
  for (std::size_t t = 0; t < frames.size(); ++t) {
    EXPECT_EQ(primary.observations[t], frames[t].first);
    EXPECT_EQ(primary.previous_commands[t], static_cast<double>(t));
  }
  supervisor.reset();
  EXPECT_FALSE(supervisor.engaged());
  EXPECT_EQ(primary.resets, 1);
  EXPECT_EQ(fallback.resets, 1);
}

TEST(Supervisor, NonFiniteObservationIsOutOfRange) {
  Recorder primary(1.0), fallback(-1.0);
  Supervisor supervisor(primary, fallback, {0.5, 1});
  Eigen::VectorXd o(2), prev = Eigen::VectorXd::Zero(2), a(2);
  o << std::numeric_limits<double>::quiet_NaN(), 0.0;
  supervisor.act(o, prev, a);
  EXPECT_EQ(a[0], -1.0);
}

TEST(Supervisor, KeepsAPositiveFeedbackControllerBoundedOnTheLoop) {
  // An "integrator" of negative gain pushes the wrong way: alone it runs the corrector to its stroke; supervised by
  // the optimal-ish integrator it is caught each time the residual leaves +-0.5 lambda/D.
  config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear", "loop.stroke_limit_rad=4"});
  s.loop.episode_length = 2000;
  loop::TipTiltEnvironment env(s);
  Integrator wrong(-0.2), integrator(0.3);
  const auto alone = control::run_closed_loop(env, wrong, 5, 2000);
  Supervisor supervisor(wrong, integrator, {0.5, 20});
  const auto supervised = control::run_closed_loop(env, supervisor, 5, 2000);
  EXPECT_GT(alone.runaway_frames, 0u);
  EXPECT_EQ(supervised.runaway_frames, 0u);
  EXPECT_GT(supervisor.counters().takeovers, 0u);
  EXPECT_LT(supervisor.counters().fallback_frames, 2000u);
  EXPECT_LT(stats::rms(supervised.residual).total, 0.5 * stats::rms(alone.residual).total);
}

TEST(Supervisor, RejectsABadConfiguration) {
  Recorder primary(1.0), fallback(-1.0);
  EXPECT_THROW(Supervisor(primary, fallback, {0.0, 3}), Error);
  EXPECT_THROW(Supervisor(primary, fallback, {0.5, 0}), Error);
}

}  // namespace
}  // namespace aorl::control
