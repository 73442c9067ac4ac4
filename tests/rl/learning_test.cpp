// The learner must learn: a short training on an easy environment beats the integrator with its best gain.
//
// Environment: one axis, lag 2 frames, one 20 Hz vibration of 0.5 lambda/D, linear sensor, 200-frame episodes, runaway
// beyond 2 lambda/D. The integrator's best gain (about 0.8) leaves about 0.069 lambda/D; a controller that predicts
// the sinusoid two frames ahead can do far better. The learner uses the stabilised preset with small networks,
// stored LSTM states and a faster target update, so that 20 episodes (15 of training, 1500 steps) take a few seconds.
// (The quadratic critic head has 40.)
// Seeded and single-threaded, so the run is the same every time.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "aorl/config/scenario.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "aorl/rl/critic_check.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg.hpp"
#include "aorl/rl/toy_environment.hpp"

namespace aorl::rl {
namespace {

class Integrator final : public control::Controller {
 public:
  explicit Integrator(double gain) : gain_(gain) {}
  std::string name() const override { return "integrator"; }
  void reset() override {}
  void act(const Eigen::Ref<const Eigen::VectorXd>& o, const Eigen::Ref<const Eigen::VectorXd>&,
           Eigen::Ref<Eigen::VectorXd> a) override {
    a = gain_ * units::kRadPerLambdaD * o;
  }

 private:
  double gain_;
};

// 20 episodes of the stabilised learner on one vibrating axis (measured: 2.09x below the best integrator). The critic
// check is asserted where it was calibrated, after those 20 episodes: near convergence the critic's gradient can point
// against the measured one (after 40 episodes: cosine -0.49).
TEST(Learning, ShortTrainingBeatsTheBestIntegratorOnAnEasyEnvironment) {
  ToyEnvironmentParams p;
  p.axes = 1;
  p.lag_frames = 2;
  p.episode_length = 200;
  p.vibrations = {{0, 20.0, 0.5}};
  p.runaway_lambda_d = 2.0;
  ToyEnvironment env(p);

  RdpgConfig c = RdpgConfig::stabilised();
  c.lstm_size = 32;
  c.hidden_size = 32;
  c.batch_size = 32;
  c.sequence_length = 10;
  c.initial_state = InitialState::kStored;
  c.train_steps_per_episode = 100;
  c.episodes = 20;
  c.actor_lr = 1e-4;
  c.tau = 1e-2;
  c.sigma0_rad = 0.1;
  c.critic_warmup_steps = 300;
  c.integrator_gain = 0.5;
  c.eval_episodes = 8;
  c.seed = 1;
  c.threads = 1;

  const auto start = std::chrono::steady_clock::now();
  Rdpg learner(c, env);
  const auto seeds = learner.eval_seeds();

  // The integrator with its best gain on the same evaluation episodes (grid 0.05 .. 1.5).
  double best_integrator = 1e9, best_gain = 0.0;
  for (int i = 1; i <= 30; ++i) {
    Integrator integrator(0.05 * i);
    const double rms = evaluate_rms(env, integrator, seeds);
    if (rms < best_integrator) best_integrator = rms, best_gain = 0.05 * i;
  }
  Integrator initial(c.integrator_gain);
  const double initial_rms = evaluate_rms(env, initial, seeds);

  learner.train();
  const double rl = learner.evaluate();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("integrator g=%.2f: %.4f lambda/D; best integrator g=%.2f: %.4f; RL after %lld frames: %.4f "
              "(%.2fx lower than the best integrator), %.1f s\n",
              c.integrator_gain, initial_rms, best_gain, best_integrator,
              static_cast<long long>(learner.counters.iterations), rl, best_integrator / rl, seconds);

  EXPECT_LT(rl, 0.75 * best_integrator);
  EXPECT_LT(rl, 0.5 * initial_rms);  // far from the integrator it was initialised to behave like
  for (const auto& row : learner.log) EXPECT_FALSE(row.runaway) << "episode " << row.episode;

  // On this noise-free loop the future follows from the past, so the measured derivative of the return is that of
  // Q itself, and the trained critic must point the way it does (measured: cosine 0.48, 80 % of the signs; an
  // unrelated gradient gives 0 and 50 %).
  const CriticCheck check = check_critic(learner);
  std::printf("critic check: cosine %.3f, same sign %.0f %%, slope %.3f over %zu samples\n", check.cosine,
              100.0 * check.sign_agreement, check.slope, check.samples.size());
  EXPECT_GT(check.cosine, 0.25);
  EXPECT_GT(check.sign_agreement, 0.65);
}

TEST(LearningOnTheSimulator, RunsOnTheTipTiltEnvironment) {
  // The learner on the real loop (optics, centre of gravity, lag 3, the paper's vibrations), briefly: the contract
  // between the two holds (sizes, applied actions, runaway termination, evaluation) and the pre-trained actor already
  // closes the loop about as well as the integrator it imitates.
  auto scenario = config::load_scenario("vibrations", {"loop.episode_length=200", "loop.stroke_limit_rad=4"});
  loop::TipTiltEnvironment env(scenario);
  RdpgConfig c = RdpgConfig::stabilised();
  c.lstm_size = 16;
  c.hidden_size = 16;
  c.batch_size = 8;
  c.sequence_length = 10;
  c.burn_in = 10;
  c.warmup_episodes = 2;
  c.integrator_episodes = 2;
  c.pretrain_steps = 300;
  c.integrator_gain = 0.286;
  c.train_steps_per_episode = 5;
  c.critic_warmup_steps = 5;
  c.episodes = 3;
  c.eval_episodes = 2;
  Rdpg learner(c, env);
  learner.train();
  ASSERT_EQ(learner.counters.episode, 3);
  EXPECT_EQ(learner.network.observation_size, 2);
  Integrator integrator(c.integrator_gain);
  const double reference = evaluate_rms(env, integrator, learner.eval_seeds());
  const double rl = learner.evaluate();
  std::printf("tip/tilt loop: integrator %.4f, pre-trained actor %.4f lambda/D\n", reference, rl);
  EXPECT_TRUE(std::isfinite(rl));
  EXPECT_LT(rl, 1.5 * reference);
}

}  // namespace
}  // namespace aorl::rl
