#include "aorl/rl/critic_check.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "aorl/core/error.hpp"
#include "aorl/rl/toy_environment.hpp"

namespace aorl::rl {
namespace {

ToyEnvironmentParams toy() {
  ToyEnvironmentParams p;
  p.axes = 2;
  p.lag_frames = 2;
  p.episode_length = 120;
  p.vibrations = {{0, 25.0, 0.5}, {1, 40.0, 0.3}};
  return p;
}

RdpgConfig small() {
  RdpgConfig c;
  c.lstm_size = 8;
  c.hidden_size = 8;
  c.gamma = 0.9;
  c.output_init = 0.3;  // commands and Q of some size
  c.eval_episodes = 2;
  c.seed = 5;
  return c;
}

TEST(CriticCheck, SamplesFramesWithAFullHorizonOnEveryAxis) {
  ToyEnvironment env(toy());
  Rdpg learner(small(), env);
  CriticCheckOptions options;
  options.frames_per_episode = 3;
  const CriticCheck check = check_critic(learner, options);
  // gamma^k < 1e-3 needs 66 frames, more than half the episode: the horizon is 60.
  EXPECT_EQ(check.horizon, 60);
  EXPECT_DOUBLE_EQ(check.truncation_weight, std::pow(0.9, 60));
  EXPECT_DOUBLE_EQ(check.delta_rad, 0.01 * learner.network.action_limit);
  ASSERT_EQ(check.samples.size(), 2u * 3u * 2u);  // episodes x frames x axes
  for (const auto& s : check.samples) {
    EXPECT_GE(s.frame, 50);
    EXPECT_LE(s.frame, 120 - 60);
    EXPECT_TRUE(std::isfinite(s.critic_gradient) && std::isfinite(s.measured_gradient));
  }
  EXPECT_EQ(check.samples[0].frame, 50);
  EXPECT_EQ(check.samples[2].frame, 55);
  EXPECT_EQ(check.samples[4].frame, 60);
  EXPECT_GE(check.sign_agreement, 0.0);
  EXPECT_LE(check.sign_agreement, 1.0);
  EXPECT_LE(std::abs(check.cosine), 1.0 + 1e-12);
  const auto json = to_json(check);
  EXPECT_EQ(json["samples"].size(), check.samples.size());
  EXPECT_EQ(json["horizon_frames"], 60);

  options.horizon = 200;
  EXPECT_THROW(check_critic(learner, options), Error);  // longer than the episodes
}

// The critic's gradient is that of its own Q at the recorded action (a central difference of the head agrees), and
// the measured one is a derivative of the loop (halving the offset changes it little): what the two numbers claim.
TEST(CriticCheck, BothGradientsAreDerivatives) {
  ToyEnvironment env(toy());
  Rdpg learner(small(), env);
  CriticCheckOptions options;
  options.seeds = {17};
  options.frames_per_episode = 2;
  const CriticCheck check = check_critic(learner, options);
  ASSERT_EQ(check.samples.size(), 4u);

  // Q along the noise-free episode of seed 17 with the recorded action of one frame moved by +-eps.
  const Episode e = learner.collect(17, 0.0, false).episode;
  ReplayBuffer one(2, 2, 1);
  one.add(e);
  const SequenceBatch b = one.make_batch({{0, 0}}, e.length, 0);
  torch::NoGradGuard no_grad;
  LstmState state = learner.critic->lstm->zero_state(1);
  const torch::Tensor features = learner.critic->features(b.inputs.slice(0, 0, e.length), state);
  const double eps = 1e-3;
  for (const auto& s : check.samples) {
    auto moved = [&](double by) {
      torch::Tensor actions = b.actions.clone();
      actions[s.frame][0][s.axis] += by;
      return learner.critic->head(features, actions)[s.frame][0][0].item<double>();
    };
    const double difference = (moved(eps) - moved(-eps)) / (2 * eps);
    EXPECT_NEAR(s.critic_gradient, difference, 1e-3 * (1.0 + std::abs(difference))) << s.frame << " " << s.axis;
  }
  options.delta_rad = check.delta_rad / 2;
  const CriticCheck finer = check_critic(learner, options);
  for (std::size_t k = 0; k < check.samples.size(); ++k) {
    const double m = check.samples[k].measured_gradient;
    EXPECT_NE(m, 0.0) << k;
    EXPECT_NEAR(finer.samples[k].measured_gradient, m, 0.05 * std::abs(m)) << k;
  }
}

// A critic that points the other way (its output negated) gets the opposite cosine and sign agreement: the check
// measures the direction the actor is sent, not something every critic passes.
TEST(CriticCheck, ANegatedCriticPointsTheOtherWay) {
  ToyEnvironment env(toy());
  Rdpg learner(small(), env);
  const CriticCheck check = check_critic(learner);
  {
    torch::NoGradGuard no_grad;
    learner.critic->out->weight.neg_();
    learner.critic->out->bias.neg_();
  }
  const CriticCheck negated = check_critic(learner);
  ASSERT_EQ(negated.samples.size(), check.samples.size());
  EXPECT_NEAR(negated.cosine, -check.cosine, 1e-9);
  EXPECT_NEAR(negated.slope, -check.slope, 1e-9 * (1.0 + std::abs(check.slope)));
  EXPECT_NEAR(negated.sign_agreement, 1.0 - check.sign_agreement, 1e-12);
  EXPECT_NEAR(negated.q_return_correlation, -check.q_return_correlation, 1e-9);
  EXPECT_GT(std::abs(check.cosine), 1e-3);
}

}  // namespace
}  // namespace aorl::rl
