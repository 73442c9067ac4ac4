#include "aorl/rl/rdpg.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <Eigen/QR>
#include <algorithm>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <tuple>

#include "aorl/control/integrator.hpp"
#include "aorl/control/supervisor.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg_keys.hpp"
#include "aorl/rl/toy_environment.hpp"
#include "aorl/config/scenario.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::rl {
namespace {

ToyEnvironmentParams toy() {
  ToyEnvironmentParams p;
  p.axes = 2;
  p.lag_frames = 2;
  p.episode_length = 40;
  p.vibrations = {{0, 25.0, 0.5}, {1, 40.0, 0.3}};
  return p;
}

RdpgConfig small(InitialState mode = InitialState::kZero) {
  RdpgConfig c;
  c.lstm_size = 8;
  c.hidden_size = 8;
  c.batch_size = 4;
  c.sequence_length = 6;
  c.burn_in = 5;
  c.initial_state = mode;
  c.warmup_episodes = 2;
  c.train_steps_per_episode = 3;
  c.actor_lr = 1e-3;
  c.seed = 11;
  return c;
}

// A learner whose buffer holds three episodes, one of them cut short by a terminal runaway.
struct Fixture {
  explicit Fixture(RdpgConfig c = small()) : env(toy()), learner(c, env) {
    for (int k = 0; k < 3; ++k) learner.replay.add(learner.collect(static_cast<std::uint64_t>(k), 0.2, k == 1).episode);
    Episode last = learner.replay.episode(2);
    last.length = 9;  // cut it, as a runaway termination would
    last.terminal = true;
    last.observations.resize(10 * 2);
    last.actions.resize(9 * 2);
    last.rewards.resize(9);
    if (!last.actor_h.empty()) {
      for (auto* v : {&last.actor_h, &last.actor_c, &last.critic_h, &last.critic_c}) v->resize(10 * 8);
    }
    learner.replay.add(last);
  }
  ToyEnvironment env;
  Rdpg learner;
};

// Q'(h_t, pi'(h_t)) for t = 0 .. l of window n, the target networks run one frame at a time from a zero state.
std::vector<double> target_values(Rdpg& L, const SequenceBatch& batch, int n) {
  torch::NoGradGuard no_grad;
  Critic critic = L.target_critic;
  auto sa = L.target_actor->lstm->zero_state(1);
  auto sc = critic->lstm->zero_state(1);
  std::vector<double> q(static_cast<std::size_t>(batch.inputs.size(0)));
  for (std::size_t t = 0; t < q.size(); ++t) {
    auto x = batch.inputs[static_cast<std::int64_t>(t)].slice(0, n, n + 1);
    auto a = L.target_actor->step(x, sa);
    sc = critic->lstm->step(x, sc);
    q[t] = critic->head(sc.h, a).item<double>();
  }
  return q;
}

TEST(Rdpg, BellmanTargetsMatchAHandComputation) {
  Fixture f;
  auto& L = f.learner;
  // Windows: inside an episode, at its end (the last transition bootstraps from o_T), and across a terminal end.
  auto batch = L.replay.make_batch({{0, 10}, {1, 34}, {3, 5}}, 6, 0);
  auto y = L.losses(batch).y;
  const double gamma = L.config.gamma;
  torch::NoGradGuard no_grad;
  for (int n = 0; n < 3; ++n) {
    const std::vector<double> q_next = target_values(L, batch, n);
    for (int k = 0; k < 6; ++k) {
      if (batch.mask[k][n][0].item<float>() == 0.0F) continue;
      const double r = batch.rewards[k][n][0].item<double>();
      const bool terminal = batch.terminal[k][n][0].item<float>() > 0.5F;
      const double expected =
          terminal ? r + gamma * r / (1.0 - gamma) : r + gamma * q_next[static_cast<std::size_t>(k + 1)];
      EXPECT_NEAR(y[k][n][0].item<double>(), expected, 1e-6 + 1e-5 * std::abs(expected)) << n << " " << k;
    }
  }
  // The terminal window really has a terminal transition and padding after it.
  EXPECT_EQ(batch.terminal[3][2][0].item<float>(), 1.0F);
  EXPECT_EQ(batch.mask[4][2][0].item<float>(), 0.0F);
}

TEST(Rdpg, TheActorLearnsFromTheEndOfTheCriticWarmUpOn) {
  auto c = small();
  c.critic_warmup_steps = 3;
  Fixture f(c);
  std::vector<bool> learns;
  for (std::int64_t step = 0; step < 8; ++step) learns.push_back(f.learner.actor_learns_at(step));
  EXPECT_EQ(learns, (std::vector<bool>{false, false, false, true, true, true, true, true}));
  // A step that does not update the actor leaves it as it was and still moves the critic.
  const auto before = f.learner.actor->parameters()[0].clone();
  const auto critic_before = f.learner.critic->parameters()[0].clone();
  f.learner.update(f.learner.sample(), f.learner.actor_learns_at(2));
  EXPECT_TRUE(torch::equal(before, f.learner.actor->parameters()[0]));
  EXPECT_FALSE(torch::equal(critic_before, f.learner.critic->parameters()[0]));
}

TEST(Rdpg, CriticLossIsHalfTheMaskedMeanSquaredError) {
  Fixture f;
  auto batch = f.learner.replay.make_batch({{0, 3}, {3, 5}}, 6, 0);
  auto L = f.learner.losses(batch);
  auto diff = (L.y - L.q).detach();
  double sum = 0.0;
  int count = 0;
  for (int k = 0; k < 6; ++k) {
    for (int n = 0; n < 2; ++n) {
      if (batch.mask[k][n][0].item<float>() == 0.0F) continue;
      sum += std::pow(diff[k][n][0].item<double>(), 2);
      ++count;
    }
  }
  EXPECT_EQ(count, 6 + 4);
  EXPECT_NEAR(L.critic_loss.item<double>(), 0.5 * sum / count, 1e-9 + 1e-5 * sum);
}

TEST(Rdpg, BurnInStateEqualsRunningOverThePrecedingFrames) {
  Fixture f(small(InitialState::kBurnIn));
  auto& L = f.learner;
  const auto& e = L.replay.episode(0);
  auto batch = L.replay.make_batch({{0, 12}, {0, 2}}, 6, 5);
  auto states = L.window_states(batch);
  torch::NoGradGuard no_grad;
  for (int n = 0; n < 2; ++n) {
    const int s = n == 0 ? 12 : 2;
    auto ref = L.critic->lstm->zero_state(1);
    for (int t = std::max(0, s - 5); t < s; ++t) {
      auto x = torch::zeros({1, 4});
      x[0][0] = e.observations[static_cast<std::size_t>(2 * t)];
      x[0][1] = e.observations[static_cast<std::size_t>(2 * t + 1)];
      if (t > 0) {
        x[0][2] = e.actions[static_cast<std::size_t>(2 * (t - 1))];
        x[0][3] = e.actions[static_cast<std::size_t>(2 * (t - 1) + 1)];
      }
      ref = L.critic->lstm->step(x, ref);
    }
    EXPECT_TRUE(torch::allclose(states.critic.h.slice(0, n, n + 1), ref.h, 1e-5, 1e-6)) << n;
    EXPECT_TRUE(torch::allclose(states.critic.c.slice(0, n, n + 1), ref.c, 1e-5, 1e-6)) << n;
  }
}

TEST(Rdpg, StoredStatesAreThoseOfCollection) {
  Fixture f(small(InitialState::kStored));
  auto& L = f.learner;
  ASSERT_TRUE(L.replay.has_stored_states());
  const auto& e = L.replay.episode(0);  // collected by the policy
  // Re-run the actor over the episode's inputs: its state before x_t is the stored row t.
  torch::NoGradGuard no_grad;
  auto s = L.actor->lstm->zero_state(1);
  for (int t = 0; t < 20; ++t) {
    for (int k = 0; k < 8; ++k) {
      EXPECT_NEAR(s.h[0][k].item<float>(), e.actor_h[static_cast<std::size_t>(8 * t + k)], 1e-6);
    }
    auto x = torch::zeros({1, 4});
    x[0][0] = e.observations[static_cast<std::size_t>(2 * t)];
    x[0][1] = e.observations[static_cast<std::size_t>(2 * t + 1)];
    if (t > 0) {
      x[0][2] = e.actions[static_cast<std::size_t>(2 * (t - 1))];
      x[0][3] = e.actions[static_cast<std::size_t>(2 * (t - 1) + 1)];
    }
    s = L.actor->lstm->step(x, s);
  }
}

// The state's commands beyond a_{t-1} (a command history, the command integral) reach the actor alike while
// collecting, in replay windows and in the deployed policy, which is fed only (o_t, a_{t-1}) each frame.
void expect_the_commands_alike_in_collection_replay_and_the_policy(RdpgConfig c) {
  c.output_init = 0.3;  // commands large enough to matter in the inputs
  ToyEnvironment env(toy());
  Rdpg L(c, env);
  ASSERT_EQ(L.network.input_size(), 2 + (c.command_history + (c.command_integral ? 1 : 0)) * 2 +
                                        static_cast<std::int64_t>(c.input_memory.size()) * (2 + 2));
  const Episode e = L.collect(5, 0.0, false).episode;
  ASSERT_EQ(e.length, 40);
  // Training sees the episode's inputs: the actor run over them from a zero state gives the collected commands.
  L.replay.add(e);
  const auto batch = L.replay.make_batch({{0, 0}}, e.length, 0);
  torch::NoGradGuard no_grad;
  auto state = L.actor->lstm->zero_state(1);
  const auto replayed = L.actor->forward(batch.inputs, state);
  // The deployed policy, fed only (o_t, a_{t-1}) each frame, keeps the older commands itself.
  RlPolicy policy(L.actor);
  policy.reset();
  Eigen::VectorXd observation = env.reset(5), previous = Eigen::VectorXd::Zero(2), action(2);
  double largest = 0.0;
  for (std::int64_t t = 0; t < e.length; ++t) {
    policy.act(observation, previous, action);
    for (int i = 0; i < 2; ++i) {
      const double collected = e.actions[static_cast<std::size_t>(2 * t + i)];
      EXPECT_NEAR(replayed[t][0][i].item<double>(), collected, 1e-5) << t;
      EXPECT_NEAR(action[i], collected, 1e-5) << t;
      largest = std::max(largest, std::abs(collected));
    }
    previous = action;
    observation = env.step(action).observation;
  }
  EXPECT_GT(largest, 1e-3);
  // Without the commands beyond a_{t-1} the same weights act differently: they are inputs, not ignored.
  auto paper_inputs = batch.inputs.clone();
  paper_inputs.slice(2, 4).zero_();
  state = L.actor->lstm->zero_state(1);
  EXPECT_GT((L.actor->forward(paper_inputs, state) - replayed).abs().max().item<double>(), 1e-4);
}

TEST(Rdpg, ACommandHistoryReachesTheActorAlikeInCollectionReplayAndThePolicy) {
  RdpgConfig c = small();
  c.command_history = 3;
  expect_the_commands_alike_in_collection_replay_and_the_policy(c);
}

TEST(Rdpg, TheCommandIntegralReachesTheActorAlikeInCollectionReplayAndThePolicy) {
  RdpgConfig c = small();
  c.command_integral = true;
  expect_the_commands_alike_in_collection_replay_and_the_policy(c);
  c.command_history = 2;
  expect_the_commands_alike_in_collection_replay_and_the_policy(c);
}

TEST(Rdpg, TheInputMemoryReachesTheActorAlikeInCollectionReplayAndThePolicy) {
  RdpgConfig c = small();
  c.command_integral = true;
  c.input_memory = {2, 30};
  expect_the_commands_alike_in_collection_replay_and_the_policy(c);
}

TEST(Rdpg, ActorGradientFlowsOnlyThroughTheCritic) {
  Fixture f(small(InitialState::kBurnIn));
  auto& L = f.learner;
  auto batch = L.replay.make_batch({{0, 10}, {1, 20}, {3, 4}}, 6, 5);
  auto actor_params = L.actor->parameters();

  // The critic's loss does not reach the actor at all.
  {
    auto losses = L.losses(batch);
    auto g = torch::autograd::grad({losses.critic_loss}, actor_params, {}, false, false, /*allow_unused=*/true);
    for (const auto& t : g) EXPECT_FALSE(t.defined() && t.abs().sum().item<double>() != 0.0);
  }

  // The actor's gradient is dQ/da (the critic's) times dpi/dtheta: the chain rule done by hand gives the same.
  auto losses = L.losses(batch);
  auto direct = torch::autograd::grad({losses.actor_loss}, actor_params);
  auto states = L.window_states(batch);
  auto inputs = batch.inputs.narrow(0, 0, 6);
  auto features = L.critic->features(inputs, states.critic).detach();
  auto pi = L.actor->forward(inputs, states.actor);
  auto a = pi.detach().requires_grad_(true);
  auto objective = -(L.critic->head(features, a) * batch.mask).sum() / batch.mask.sum();
  auto dq_da = torch::autograd::grad({objective}, {a})[0];
  auto chained = torch::autograd::grad({pi}, actor_params, {dq_da});
  ASSERT_EQ(direct.size(), chained.size());
  double norm = 0.0;
  for (std::size_t i = 0; i < direct.size(); ++i) {
    EXPECT_TRUE(torch::allclose(direct[i], chained[i], 1e-4, 1e-7)) << i;
    norm += direct[i].abs().sum().item<double>();
  }
  EXPECT_GT(norm, 0.0);
}

TEST(Rdpg, BehaviourCloningAddsTheNormalisedDistanceToTheIntegrator) {
  // Two learners with the same networks, without and with the TD3+BC term: the second's actor loss must be the
  // first's divided by E|Q(h, pi(h))| plus w E[|pi - a_int|^2] / E[|a_int|^2], a_int = g (pi/2) o, computed here.
  auto with_bc = small();
  with_bc.bc_weight = 0.5;
  with_bc.integrator_gain = 0.4;
  Fixture plain(small()), cloned(with_bc);
  auto batch = plain.learner.replay.make_batch({{0, 10}, {1, 20}, {3, 2}}, 6, 0);
  auto lp = plain.learner.losses(batch);
  auto lc = cloned.learner.losses(batch);
  EXPECT_FALSE(lp.bc_distance.defined());
  ASSERT_TRUE(lc.bc_distance.defined());

  torch::NoGradGuard no_grad;
  auto& L = cloned.learner;
  auto states = L.window_states(batch);
  auto inputs = batch.inputs.narrow(0, 0, 6);
  auto pi = L.actor->forward(inputs, states.actor);
  auto q_pi = L.critic->head(L.critic->features(inputs, states.critic), pi);
  const double frames = batch.mask.sum().item<double>();
  auto mean = [&](const torch::Tensor& x) { return (x * batch.mask).sum().item<double>() / frames; };
  auto a_int = 0.4 * units::kRadPerLambdaD * inputs.narrow(2, 0, 2);
  const double distance = mean((pi - a_int).pow(2).sum(2, true)) / mean(a_int.pow(2).sum(2, true));
  EXPECT_NEAR(lc.bc_distance.item<double>(), distance, 1e-5 * distance);
  const double expected = lp.actor_loss.item<double>() / mean(q_pi.abs()) + 0.5 * distance;
  EXPECT_NEAR(lc.actor_loss.item<double>(), expected, 1e-5 * std::abs(expected));
  EXPECT_NEAR(lp.actor_loss.item<double>(), -mean(q_pi), 1e-6);
}

TEST(Rdpg, BehaviourCloningPullsTheActorTowardTheIntegrator) {
  // With a large weight the cloning term dominates: training steps bring the actor close to the integrator.
  auto c = small();
  c.bc_weight = 100.0;
  c.integrator_gain = 0.4;
  Fixture f(c);
  auto batch = f.learner.replay.make_batch({{0, 10}, {1, 20}, {3, 2}}, 6, 0);
  const double before = f.learner.losses(batch).bc_distance.item<double>();
  for (int j = 0; j < 300; ++j) f.learner.update(batch, true);
  const double after = f.learner.losses(batch).bc_distance.item<double>();
  EXPECT_LT(after, 0.1 * before) << before << " -> " << after;
  EXPECT_LT(after, 0.1);
}

// bc_target = "initial_actor": the cloning term measures the distance to a frozen copy of the actor made when its
// pre-training ends, zero there, and the copy stays as it was while the actor learns.
TEST(Rdpg, BehaviourCloningTowardTheInitialActorStartsAtZeroAndKeepsTheCopyFrozen) {
  auto c = small(InitialState::kBurnIn);
  c.bc_weight = 0.5;
  c.bc_target = BcTarget::kInitialActor;
  c.pretrain_steps = 5;
  Fixture f(c);
  auto& L = f.learner;
  auto batch = L.replay.make_batch({{0, 10}, {1, 20}, {3, 2}}, 6, 5);
  try {
    L.losses(batch);
    ADD_FAILURE() << "no error before the initial actor is set";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rdpg.bc_target = \"initial_actor\""), std::string::npos) << e.what();
  }
  ASSERT_TRUE(L.pretrain_actor());
  ASSERT_TRUE(L.reference_actor);
  EXPECT_EQ(L.losses(batch).bc_distance.item<double>(), 0.0);
  std::vector<torch::Tensor> reference;
  for (const auto& p : L.reference_actor->parameters()) reference.push_back(p.detach().clone());
  for (int k = 0; k < 5; ++k) L.update(batch, true);
  EXPECT_GT(L.losses(batch).bc_distance.item<double>(), 0.0);
  auto after = L.reference_actor->parameters();
  for (std::size_t i = 0; i < after.size(); ++i) EXPECT_TRUE(torch::equal(after[i], reference[i])) << i;
  // With the integrator as the target (the default) there is no copy.
  c.bc_target = BcTarget::kIntegrator;
  Fixture g(c);
  ASSERT_TRUE(g.learner.pretrain_actor());
  EXPECT_FALSE(g.learner.reference_actor);
}

TEST(Rdpg, BehaviourCloningDistanceIsInTheTrainingLog) {
  // A step reports the distance of its losses; an episode's row the mean over its steps; -1 without the term.
  auto c = small();
  c.bc_weight = 0.5;
  c.integrator_gain = 0.4;
  Fixture f(c);
  auto batch = f.learner.replay.make_batch({{0, 10}, {1, 20}, {3, 2}}, 6, 0);
  const double distance = f.learner.losses(batch).bc_distance.item<double>();
  EXPECT_EQ(f.learner.update(batch, true).bc_distance, distance);
  EXPECT_EQ(f.learner.train_episode().bc_distance, -1.0);  // the first of two warm-up episodes: no training step
  const EpisodeLog row = f.learner.train_episode();
  EXPECT_EQ(row.train_steps, c.train_steps_per_episode);
  EXPECT_GT(row.bc_distance, 0.0);
  const std::string line = episode_log_row(row);
  EXPECT_NE(line.find(fmt::format(",{},{}", row.bc_distance, row.wall_s)), std::string::npos) << line;

  c.bc_weight = 0.0;
  Fixture plain(c);
  EXPECT_EQ(plain.learner.update(batch, true).bc_distance, -1.0);
  plain.learner.train_episode();
  EXPECT_EQ(plain.learner.train_episode().bc_distance, -1.0);
}

TEST(Rdpg, UpdateMovesEachNetworkByItsOwnLossOnly) {
  // Two identical learners: one step with and one without the actor update. The critics must end identical (the
  // actor loss does not touch the critic), the actors must differ, and the targets move by tau.
  Fixture a, b;
  auto batch = a.learner.replay.make_batch({{0, 10}, {1, 20}, {3, 2}}, 6, 0);
  std::vector<torch::Tensor> target_before;
  for (const auto& p : a.learner.target_critic->parameters()) target_before.push_back(p.detach().clone());
  a.learner.update(batch, true);
  b.learner.update(batch, false);
  auto ca = a.learner.critic->parameters(), cb = b.learner.critic->parameters();
  for (std::size_t i = 0; i < ca.size(); ++i) EXPECT_TRUE(torch::equal(ca[i], cb[i])) << i;
  bool actor_moved = false;
  auto aa = a.learner.actor->parameters(), ab = b.learner.actor->parameters();
  for (std::size_t i = 0; i < aa.size(); ++i) actor_moved |= !torch::equal(aa[i], ab[i]);
  EXPECT_TRUE(actor_moved);
  auto tc = a.learner.target_critic->parameters();
  const double tau = a.learner.config.tau;
  for (std::size_t i = 0; i < tc.size(); ++i) {
    EXPECT_TRUE(torch::allclose(tc[i], tau * ca[i] + (1.0 - tau) * target_before[i], 1e-5, 1e-7)) << i;
  }
}

// The actor's optimizer is Adam: its first step moves every weight with a gradient by about actor_lr, whatever the
// gradient's size.
TEST(Rdpg, TheActorsFirstAdamStepMovesEveryWeightWithAGradientByTheLearningRate) {
  auto c = small(InitialState::kBurnIn);
  c.actor_lr = 1e-2;
  Fixture f(c);
  auto& L = f.learner;
  auto batch = L.replay.make_batch({{0, 10}, {1, 20}, {3, 4}}, 6, 5);
  auto params = L.actor->parameters();
  auto gradients = torch::autograd::grad({L.losses(batch).actor_loss}, params);
  std::vector<torch::Tensor> before;
  for (const auto& p : params) before.push_back(p.detach().clone());
  L.update(batch, true);
  for (std::size_t i = 0; i < params.size(); ++i) {
    const auto step = params[i].detach() - before[i];
    const auto moved = gradients[i].abs() > 1e-6;  // Adam: |step| = lr |g| / (|g| + eps) ~ lr
    EXPECT_TRUE(torch::allclose(step.abs().masked_select(moved),
                                torch::full_like(step.masked_select(moved), c.actor_lr), 1e-2, 0.0))
        << i;
  }
}

TEST(Rdpg, NonFiniteLossStopsBeforeAnyChange) {
  Fixture f;
  auto batch = f.learner.replay.make_batch({{0, 10}, {1, 20}}, 6, 0);
  batch.rewards[2][1][0] = std::numeric_limits<float>::quiet_NaN();
  std::vector<torch::Tensor> before;
  for (const auto& p : f.learner.critic->parameters()) before.push_back(p.detach().clone());
  EXPECT_THROW(f.learner.update(batch), Error);
  auto after = f.learner.critic->parameters();
  for (std::size_t i = 0; i < after.size(); ++i) EXPECT_TRUE(torch::equal(after[i], before[i]));
}

// A learner of the small networks for the pre-training tests (16 units, burn-in windows), integrator_gain g.
RdpgConfig pretraining_config(double g) {
  auto c = small(InitialState::kBurnIn);
  c.lstm_size = 16;
  c.hidden_size = 16;
  c.integrator_gain = g;
  return c;
}

// 400 pre-training steps of `learner` (its buffer filled); then the actor's commands on fresh windows and what
// g (pi/2) o_t would be on them, with the first and last step's MSE.
struct PretrainedActor {
  torch::Tensor commands, integrator_unit_gain;  // [6, 32, 2] each; the latter for g = 1
  double first_mse = 0.0, last_mse = 0.0;
};
PretrainedActor pretrain(Rdpg& learner) {
  torch::optim::Adam opt(learner.actor->parameters(), torch::optim::AdamOptions(3e-3));
  Rng rng(5);
  PretrainedActor out;
  for (int j = 0; j < 400; ++j) {
    out.last_mse = learner.pretrain_step(learner.replay.sample(16, 6, 5, rng), opt);
    if (j == 0) out.first_mse = out.last_mse;
  }
  torch::NoGradGuard no_grad;
  auto batch = learner.replay.sample(32, 6, 5, rng);
  auto state = learner.window_states(batch).actor;
  auto inputs = batch.inputs.narrow(0, 0, 6);
  out.commands = learner.actor->forward(inputs, state);
  out.integrator_unit_gain = units::kRadPerLambdaD * inputs.narrow(2, 0, 2);
  return out;
}

TEST(Rdpg, PretrainingFitsTheIntegrator) {
  ToyEnvironment env(toy());
  Rdpg learner(pretraining_config(0.4), env);
  for (int k = 0; k < 4; ++k) learner.replay.add(learner.collect(static_cast<std::uint64_t>(k), 0.2, true).episode);
  const PretrainedActor fit = pretrain(learner);
  EXPECT_LT(fit.last_mse, 0.05 * fit.first_mse);
  // On fresh windows the actor now acts like a = g (pi/2) o: R^2 > 0.95.
  auto target = 0.4 * fit.integrator_unit_gain;
  const double residual = (fit.commands - target).pow(2).mean().item<double>();
  const double variance = target.var().item<double>();
  EXPECT_LT(residual, 0.05 * variance) << residual << " " << variance;
}

TEST(Rdpg, PretrainingFitsTheTeachersCommands) {
  // A teacher set on the learner collects the teacher episodes and is what pre-training fits: here an integrator of
  // another gain (0.8) than integrator_gain (0.3), so the fitted actor shows whose commands it learned.
  ToyEnvironment env(toy());
  Rdpg learner(pretraining_config(0.3), env);
  learner.teacher = std::make_unique<control::Integrator>(0.8);
  for (int k = 0; k < 4; ++k) {
    const Rollout r = learner.collect(static_cast<std::uint64_t>(k), 0.05, true);
    if (k == 0) {  // the stored commands are the teacher's plus the exploration noise (0.05 rad RMS)
      const auto& e = r.episode;
      double squared = 0.0;
      for (std::int64_t t = 0; t < e.length; ++t) {
        for (std::int64_t i = 0; i < 2; ++i) {
          const double teacher = 0.8 * units::kRadPerLambdaD * e.observations[static_cast<std::size_t>(t * 2 + i)];
          squared += std::pow(e.actions[static_cast<std::size_t>(t * 2 + i)] - teacher, 2);
        }
      }
      EXPECT_NEAR(std::sqrt(squared / (2.0 * static_cast<double>(e.length))), 0.05, 0.01);
    }
    learner.replay.add(r.episode);
  }
  const PretrainedActor fit = pretrain(learner);
  auto teacher = 0.8 * fit.integrator_unit_gain;
  const double variance = teacher.var().item<double>();
  EXPECT_LT((fit.commands - teacher).pow(2).mean().item<double>(), 0.05 * variance);
  EXPECT_GT((fit.commands - 0.3 * fit.integrator_unit_gain).pow(2).mean().item<double>(), 0.2 * variance);
}

// dagger: every frame carries the teacher's command on the trajectory actually flown, the policy's included (the
// teacher runs beside it), while the stored commands stay those applied.
TEST(Rdpg, DaggerLabelsEveryFrameWithTheTeachersCommandOnThePolicysTrajectory) {
  auto c = small();
  c.teacher = Teacher::kPredictive;
  c.dagger = true;
  c.integrator_episodes = c.warmup_episodes;
  c.output_init = 0.3;  // a policy unlike the teacher
  ToyEnvironment env(toy());
  Rdpg learner(c, env);
  learner.teacher = std::make_unique<control::Integrator>(0.8);
  for (const bool use_teacher : {true, false}) {
    const Episode e = learner.collect(7, 0.05, use_teacher).episode;
    ASSERT_EQ(e.labels.size(), e.actions.size());
    double label_error = 0.0, applied_distance = 0.0;
    for (std::int64_t t = 0; t < e.length; ++t) {
      for (std::int64_t i = 0; i < 2; ++i) {
        const auto k = static_cast<std::size_t>(t * 2 + i);
        const double teacher = 0.8 * units::kRadPerLambdaD * e.observations[k];
        label_error = std::max(label_error, std::abs(e.labels[k] - teacher));
        applied_distance += std::pow(e.actions[k] - e.labels[k], 2);
      }
    }
    const double rms = std::sqrt(applied_distance / (2.0 * static_cast<double>(e.length)));
    EXPECT_LT(label_error, 1e-6) << use_teacher;
    if (use_teacher) {
      EXPECT_NEAR(rms, 0.05, 0.015);  // the teacher's episode: its labels plus the exploration noise
    } else {
      EXPECT_GT(rms, 0.1);  // the policy's own commands
    }
  }
  auto without = c;
  without.dagger = false;
  Rdpg plain(without, env);
  plain.teacher = std::make_unique<control::Integrator>(0.8);
  EXPECT_TRUE(plain.collect(7, 0.05, true).episode.labels.empty());
}

// DAgger on the toy loop, the predictive teacher's episodes over the whole warm-up (the tests hand in an integrator
// as the teacher).
RdpgConfig dagger_config() {
  auto c = pretraining_config(0.3);
  c.teacher = Teacher::kPredictive;
  c.dagger = true;
  c.integrator_episodes = c.warmup_episodes;
  return c;
}

// After the pre-training, dagger follows each episode the policy collected with supervised steps toward the
// teacher's labels: the actor ends up commanding as the teacher would on its own trajectory, and the critic is not
// trained.
TEST(Rdpg, DaggerFitsTheTeacherOnThePolicysOwnEpisodesAndLeavesTheCritic) {
  auto c = dagger_config();
  c.pretrain_steps = 200;
  c.pretrain_lr = 3e-3;
  c.train_steps_per_episode = 150;
  c.sigma0_rad = 0.05;
  ToyEnvironment env(toy());
  Rdpg learner(c, env);
  learner.teacher = std::make_unique<control::Integrator>(0.8);
  std::vector<torch::Tensor> critic_before;
  for (const auto& p : learner.critic->parameters()) critic_before.push_back(p.detach().clone());
  std::vector<EpisodeLog> rows;
  for (int k = 0; k < 6; ++k) rows.push_back(learner.train_episode());
  EXPECT_EQ(rows[0].collector, "integrator");
  EXPECT_EQ(rows[5].collector, "policy");
  EXPECT_EQ(learner.counters.train_steps, 0);
  EXPECT_LT(rows[5].actor_loss, rows[1].actor_loss);  // the supervised MSE after the pre-training
  const auto critic_after = learner.critic->parameters();
  for (std::size_t i = 0; i < critic_before.size(); ++i) EXPECT_TRUE(torch::equal(critic_before[i], critic_after[i]));
  const Episode e = learner.collect(99, 0.0, false).episode;
  double squared = 0.0, mean = 0.0, second = 0.0;
  for (std::size_t k = 0; k < e.labels.size(); ++k) {
    squared += std::pow(e.actions[k] - e.labels[k], 2);
    mean += e.labels[k];
    second += std::pow(e.labels[k], 2);
  }
  const double n = static_cast<double>(e.labels.size());
  const double variance = second / n - std::pow(mean / n, 2);
  EXPECT_LT(squared / n, 0.05 * variance) << squared / n << " " << variance;
}

// dagger_lr: 0 runs the rounds at pretrain_lr; another rate changes them.
TEST(Rdpg, TheDaggerRoundsRunAtDaggerLr) {
  auto c = dagger_config();
  c.pretrain_steps = 20;
  c.train_steps_per_episode = 10;
  auto rounds = [&c](double dagger_lr) {
    auto config = c;
    config.dagger_lr = dagger_lr;
    ToyEnvironment env(toy());
    Rdpg learner(config, env);
    learner.teacher = std::make_unique<control::Integrator>(0.8);
    std::vector<double> mse;
    for (int k = 0; k < c.warmup_episodes + 2; ++k) mse.push_back(learner.train_episode().actor_loss);
    return mse;
  };
  const auto by_default = rounds(0.0);
  EXPECT_EQ(rounds(c.pretrain_lr), by_default);
  const auto faster = rounds(30.0 * c.pretrain_lr);
  ASSERT_EQ(faster.size(), by_default.size());
  const auto first_round = static_cast<std::size_t>(c.warmup_episodes - 1);  // the pre-training's episode
  EXPECT_NE(faster[first_round], by_default[first_round]);
  EXPECT_NE(faster.back(), by_default.back());
}

// Without a pre-training the actor learns in the DAgger rounds only: evaluated from the first round on, not before.
TEST(Rdpg, ADaggerActorWithoutPreTrainingIsEvaluatedAfterItsFirstRound) {
  auto c = dagger_config();
  c.pretrain_steps = 0;
  c.train_steps_per_episode = 5;
  c.eval_every = 1;
  ToyEnvironment env(toy());
  Rdpg learner(c, env);
  learner.teacher = std::make_unique<control::Integrator>(0.8);
  for (int k = 0; k < c.warmup_episodes + 1; ++k) {
    const EpisodeLog row = learner.train_episode();
    const bool warm = k + 1 >= c.warmup_episodes;
    EXPECT_EQ(row.eval_rms_lambda_d >= 0.0, warm) << k;
    EXPECT_EQ(learner.actor_learned(), warm) << k;
  }
  EXPECT_EQ(learner.counters.dagger_steps, 2 * c.train_steps_per_episode);
  EXPECT_EQ(learner.counters.train_steps, 0);
}

TEST(Rdpg, APredictiveTeacherMustBeHandedIn) {
  auto c = small();
  c.teacher = Teacher::kPredictive;
  c.integrator_episodes = c.warmup_episodes;
  ToyEnvironment env(toy());
  Rdpg learner(c, env);
  try {
    learner.train_episode();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rdpg.teacher = \"predictive\""), std::string::npos) << e.what();
  }
  learner.teacher = std::make_unique<control::Integrator>(0.5);
  EXPECT_EQ(learner.train_episode().collector, "integrator");  // the teacher's name
}

TEST(Rdpg, SupervisedCollectionHandsOutOfRangeFramesToTheIntegrator) {
  RdpgConfig c = small();
  c.supervise_lambda_d = 0.2;
  c.supervise_frames = 3;
  c.integrator_gain = 0.3;
  ToyEnvironment env(toy());
  Rdpg learner(c, env);
  const Rollout r = learner.collect(5, 0.0, false);
  const Episode& e = r.episode;
  // Replay the guard's decision on the stored observations: every frame it gives to the integrator carries the
  // integrator's command for that observation (no noise here), the others the policy's.
  control::RangeGuard guard({c.supervise_lambda_d, static_cast<std::size_t>(c.supervise_frames)});
  std::int64_t by_integrator = 0, by_policy = 0;
  for (std::int64_t t = 0; t < e.length; ++t) {
    Eigen::Vector2d o(e.observations[static_cast<std::size_t>(2 * t)],
                      e.observations[static_cast<std::size_t>(2 * t + 1)]);
    const bool engaged = guard.update(o);
    for (int j = 0; j < 2; ++j) {
      const double integrator = c.integrator_gain * units::kRadPerLambdaD * o[j];
      const double stored = e.actions[static_cast<std::size_t>(2 * t + j)];
      if (engaged) {
        EXPECT_NEAR(stored, integrator, 1e-6) << "frame " << t;
      } else if (std::abs(integrator) > 1e-3) {
        EXPECT_GT(std::abs(stored - integrator), 1e-6) << "frame " << t;
      }
    }
    (engaged ? by_integrator : by_policy) += 1;
  }
  EXPECT_EQ(r.supervised_frames, by_integrator);
  EXPECT_GT(by_integrator, 0);
  EXPECT_GT(by_policy, 0);
  // Off: the policy drives every frame.
  RdpgConfig off = small();
  Rdpg plain(off, env);
  EXPECT_EQ(plain.collect(5, 0.0, false).supervised_frames, 0);
}

TEST(RdpgConfig, ValidatesAndSerialises) {
  RdpgConfig c;
  EXPECT_NO_THROW(c.validate());
  c.gamma = 1.0;
  EXPECT_THROW(c.validate(), Error);
  c = RdpgConfig::stabilised();
  const auto toml = c.to_toml();
  EXPECT_NE(toml.find("actor_lr = 0.0001"), std::string::npos);
  EXPECT_NE(RdpgConfig::paper().to_toml().find("actor_lr = 1e-05"), std::string::npos);
  EXPECT_NE(toml.find("initial_state = \"burn_in\""), std::string::npos);
  EXPECT_NE(toml.find("terminate_on_runaway = true"), std::string::npos);
  EXPECT_THROW(RdpgConfig::preset("fast"), Error);
  EXPECT_EQ(parse_initial_state("stored"), InitialState::kStored);
  EXPECT_THROW(parse_initial_state("warm"), Error);
  c = RdpgConfig{};
  c.command_history = 0;
  EXPECT_THROW(c.validate(), Error);
  c = RdpgConfig{};
  c.bc_weight = -0.1;
  EXPECT_THROW(c.validate(), Error);
}

}  // namespace
}  // namespace aorl::rl

namespace aorl::rl {
namespace {

TEST(RdpgConfig, KeysFromTomlAndOverrides) {
  RdpgConfig c;
  const auto keys = apply_rdpg_table(c, "name = \"x\"\n[rdpg]\nactor_lr = 1e-4\nbatch_size = 32\n"
                                         "initial_state = \"stored\"\nterminate_on_runaway = true\n", "test.toml");
  EXPECT_EQ(keys.size(), 4U);
  EXPECT_EQ(c.actor_lr, 1e-4);
  EXPECT_EQ(c.batch_size, 32);
  EXPECT_EQ(c.initial_state, InitialState::kStored);
  EXPECT_TRUE(c.terminate_on_runaway);
  apply_rdpg_overrides(c, {"rdpg.gamma=0.95", "gate_activation=sigmoid", "critic_lr=1"});
  EXPECT_EQ(c.gamma, 0.95);
  EXPECT_EQ(c.gate_activation, GateActivation::kSigmoid);
  EXPECT_EQ(c.critic_lr, 1.0);  // an integer is accepted for a real
  // A round trip through to_toml gives the same configuration, a path with quotes and backslashes included.
  c.init_policy = R"(runs/a "quoted" dir\policy)";
  c.initial_state = InitialState::kBurnIn;
  c.command_history = 3;
  c.bc_weight = 0.25;
  set_rdpg_key(c, "command_integral", "true");
  set_rdpg_key(c, "input_memory", "[10, 100, 1000]");
  EXPECT_EQ(c.input_memory, (std::vector<std::int64_t>{10, 100, 1000}));
  EXPECT_NE(c.to_toml().find("input_memory = [10, 100, 1000]\n"), std::string::npos) << c.to_toml();
  RdpgConfig d;
  apply_rdpg_table(d, "[rdpg]\n" + c.to_toml(), "resolved");
  EXPECT_EQ(d.to_toml(), c.to_toml());
  EXPECT_EQ(d.init_policy, c.init_policy);
  // Errors name the key.
  auto message = [&](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { set_rdpg_key(c, "actor_rate", "1"); }).find("unknown key rdpg.actor_rate"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(c, "batch_size", "\"many\""); }).find("rdpg.batch_size: expected an integer"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(c, "tau", "2.0"); }).find("rdpg.tau must be in (0, 1]"), std::string::npos);
  EXPECT_EQ(c.tau, 1e-3);  // unchanged after the failed set
  EXPECT_NE(message([&] { set_rdpg_key(c, "dagger_lr", "-1e-4"); }).find("rdpg.dagger_lr must be >= 0 (0 = "),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(c, "input_memory", "10"); }).find("rdpg.input_memory: expected an array"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(c, "input_memory", "[10, 0]"); }).find("<= 2^30, got 0"),
            std::string::npos);
  EXPECT_NE(message([&] {
                RdpgConfig plain;
                set_rdpg_key(plain, "input_memory", "[10]");
              }).find("needs rdpg.command_integral"),
            std::string::npos);
  EXPECT_NE(message([&] {
                RdpgConfig plain;
                set_rdpg_key(plain, "dagger", "true");
              }).find("rdpg.dagger needs a teacher"),
            std::string::npos);
  {  // Keys that depend on each other are validated together, in any order.
    RdpgConfig plain;
    apply_rdpg_overrides(plain, {"input_memory=[10]", "command_integral=true"});
    EXPECT_EQ(plain.input_memory, std::vector<std::int64_t>{10});
  }
  {  // ... also across a scenario's [rdpg] table and the overrides on top of it (aorl train's --rdpg)
    RdpgConfig plain;
    const auto keys = apply_rdpg_table(plain, "[rdpg]\ninput_memory = [10, 100]\n", "s.toml", {"command_integral=true"});
    EXPECT_EQ(keys, (std::vector<std::string>{"input_memory", "command_integral"}));
    EXPECT_EQ(plain.input_memory, (std::vector<std::int64_t>{10, 100}));
    EXPECT_TRUE(plain.command_integral);
    const auto refused = message([&] { apply_rdpg_table(plain, "[rdpg]\ncommand_integral = true\n", "s.toml",
                                                        {"command_integral=false"}); });
    EXPECT_NE(refused.find("s.toml with the overrides: rdpg.input_memory"), std::string::npos) << refused;
    EXPECT_TRUE(plain.command_integral);  // unchanged after the refusal
  }
  EXPECT_NE(message([&] { apply_rdpg_table(c, "[rdpg]\nsigma = 1\n", "s.toml"); }).find("s.toml"), std::string::npos);
  // The predictive teacher: parsed by name; its pre-training needs teacher episodes over the whole warm-up, and
  // the cloning term (toward the integrator) does not go with it.
  RdpgConfig t;
  t.warmup_episodes = 3;
  t.integrator_episodes = 3;
  t.pretrain_steps = 10;
  set_rdpg_key(t, "teacher", "predictive");
  EXPECT_EQ(t.teacher, Teacher::kPredictive);
  EXPECT_NE(t.to_toml().find("teacher = \"predictive\""), std::string::npos);
  set_rdpg_key(t, "teacher_startup", "true");
  EXPECT_TRUE(t.teacher_startup);
  EXPECT_NE(t.to_toml().find("teacher_startup = true"), std::string::npos);
  set_rdpg_key(t, "teacher_averages", "[10, 100]");
  EXPECT_EQ(t.teacher_averages, (std::vector<std::int64_t>{10, 100}));
  EXPECT_NE(t.to_toml().find("teacher_averages = [10, 100]"), std::string::npos);
  RdpgConfig bad_averages = t;
  EXPECT_NE(message([&] { set_rdpg_key(bad_averages, "teacher_averages", "[0]"); })
                .find("rdpg.teacher_averages: time constants must be >= 1 frame"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(t, "teacher", "lqg"); }).find("expected integrator or predictive"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(t, "integrator_episodes", "2"); }).find("rdpg.integrator_episodes (2) must be"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(t, "bc_weight", "0.1"); }).find("rdpg.bc_weight clones the integrator"),
            std::string::npos);
  // ... unless the cloning is toward the initial (pre-trained) actor, which needs something to start from.
  set_rdpg_key(t, "bc_target", "\"initial_actor\"");
  EXPECT_EQ(t.bc_target, BcTarget::kInitialActor);
  set_rdpg_key(t, "bc_weight", "0.1");
  EXPECT_EQ(t.bc_weight, 0.1);
  EXPECT_NE(message([&] { set_rdpg_key(t, "pretrain_steps", "0"); }).find("needs an actor to start from"),
            std::string::npos);
  EXPECT_NE(message([&] { set_rdpg_key(t, "bc_target", "\"teacher\""); }).find("expected integrator or initial_actor"),
            std::string::npos);
  EXPECT_EQ(t.integrator_episodes, 3);
  EXPECT_NE(message([&] { set_rdpg_key(t, "teacher_id_seconds", "-1"); }).find("rdpg.teacher_id_seconds must be"),
            std::string::npos);
  EXPECT_TRUE(apply_rdpg_table(c, "[loop]\nrate_hz = 1.0\n", "none").empty());
}

// One table holds every key: DIR/rdpg.toml writes each of its keys once, in its order, each can be set by name, the
// ranges it states are the ones validate() enforces, and docs/rl.md's key list is the table's.
TEST(RdpgConfig, OneTableOfKeysGivesTheResolvedTomlTheRangesAndTheDocs) {
  const auto& keys = rdpg_keys();
  const std::string toml = RdpgConfig::stabilised().to_toml();
  std::istringstream lines(toml);
  std::string line;
  std::size_t i = 0;
  while (std::getline(lines, line)) {
    ASSERT_LT(i, keys.size()) << line;
    EXPECT_EQ(line.rfind(std::string(keys[i].name) + " = ", 0), 0U) << line;
    RdpgConfig c;
    apply_rdpg_table(c, "[rdpg]\n" + line + "\n", "one key");  // each key on its own, at the stabilised value
    ++i;
  }
  EXPECT_EQ(i, keys.size());
  EXPECT_EQ(keys.size(), 51U);
  auto message = [](const std::string& key, const std::string& value) {
    try {
      RdpgConfig c;
      set_rdpg_key(c, key, value);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  // The boundaries of the stated ranges: the first value outside is refused with the range, the boundary accepted.
  const std::vector<std::tuple<std::string, std::string, std::string, std::string>> edges{
      {"lstm_size", ">= 1", "0", "1"},         {"tau", "in (0, 1]", "0", "1"},
      {"gamma", "in [0, 1)", "1", "0"},        {"actor_lr", "> 0", "0", "1e-9"},
      {"bc_weight", ">= 0 (0 = off)", "-0.1", "0"}, {"eval_every", ">= 0 (0 = never)", "-1", "0"},
      {"threads", ">= 1", "0", "1"},           {"teacher_id_seconds", ">= 0", "inf", "0"}};
  for (const auto& [key, range, outside, boundary] : edges) {
    const auto it = std::find_if(keys.begin(), keys.end(), [&](const RdpgKey& k) { return key == k.name; });
    ASSERT_NE(it, keys.end()) << key;
    EXPECT_EQ(it->range.rfind(range, 0), 0U) << key << ": " << it->range;
    EXPECT_NE(message(key, outside).find("rdpg." + key + " must be " + it->range), std::string::npos)
        << message(key, outside);
    EXPECT_EQ(message(key, boundary), "no error") << key;
  }
  EXPECT_NE(message("integrator_gain", "nan").find("rdpg.integrator_gain must be finite"), std::string::npos);
  EXPECT_NE(describe_rdpg_keys().find("rdpg.actor_lr = 1e-05  # Adam learning rate of the actor. [> 0; stabilised: "
                                      "0.0001]\n"),
            std::string::npos)
      << describe_rdpg_keys();
  std::ifstream guide(std::string(AORL_SOURCE_DIR) + "/docs/rl.md");
  std::stringstream text;
  text << guide.rdbuf();
  EXPECT_NE(text.str().find(describe_rdpg_keys()), std::string::npos)
      << "docs/rl.md's key list differs from describe_rdpg_keys():\n"
      << describe_rdpg_keys();
}

// The keys removed from RdpgConfig (docs/rl.md). Every rdpg.toml, checkpoint and policy written before lists them: at
// their old defaults (the learner as it is now) they are read and ignored; any other value is refused with an error
// that names the file, the key and its value, and where the option's results are.
TEST(RdpgConfig, RemovedKeysAreReadAtTheirOldDefaultsAndRefusedOtherwise) {
  const std::vector<std::pair<std::string, std::string>> old_defaults{
      {"critic_head", "\"mlp\""},  {"actor_optimizer", "\"adam\""},  {"n_step", "1"},
      {"twin_critics", "false"},   {"target_noise_rad", "0.0"},      {"target_noise_clip_rad", "0.0"},
      {"actor_delay", "1"},        {"reward_shift", "0"},        {"observation_history", "1"},
      {"pseudo_open_loop", "0"},   {"input_segments", "[]"},     {"actor_skip", "false"},
      {"skip_fit", "false"},       {"skip_fit_target", "\"teacher\""}, {"skip_fit_ridge", "1e-09"},
      {"hindsight_frames", "3"},   {"hindsight_next_weight", "0.0"}, {"hindsight_jitter_frames", "0"},
      {"skip_only", "false"}};
  const RdpgConfig written = RdpgConfig::stabilised();
  // The configuration as the earlier versions wrote it: every key, the removed ones at `value` but `key`'s.
  auto old_file = [&](const std::string& key = "", const std::string& value = "") {
    std::string text = written.to_toml();
    for (const auto& [k, v] : old_defaults) text += k + " = " + (k == key ? value : v) + "\n";
    return text;
  };
  for (const auto& [key, value] : old_defaults) {
    EXPECT_EQ(written.to_toml().find(key + " = "), std::string::npos) << key << " is still written";
  }
  RdpgConfig read;
  apply_rdpg_table(read, "[rdpg]\n" + old_file(), "runs/old/rdpg.toml");
  EXPECT_EQ(read.to_toml(), written.to_toml());
  EXPECT_NO_THROW(check_retired_rdpg_keys(old_file(), "runs/old/checkpoint.pt"));
  RdpgConfig overridden = written;
  apply_rdpg_overrides(overridden, {"rdpg.n_step=1", "twin_critics=false", "critic_head=mlp", "input_segments=[]",
                                    "skip_fit_target=teacher"});
  EXPECT_EQ(overridden.to_toml(), written.to_toml());

  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::vector<std::pair<std::string, std::string>> other_values{
      {"critic_head", "\"quadratic\""}, {"actor_optimizer", "\"sgd\""}, {"n_step", "3"},
      {"twin_critics", "true"},         {"target_noise_rad", "0.05"},   {"target_noise_clip_rad", "0.2"},
      {"actor_delay", "2"},             {"reward_shift", "1"},          {"n_step", "1.5"},
      {"twin_critics", "\"no\""},      {"observation_history", "20"}, {"pseudo_open_loop", "3"},
      {"input_segments", "[2000, 6000]"}, {"input_segments", "6000"}, {"actor_skip", "true"},
      {"skip_fit", "true"},             {"skip_fit_target", "\"hindsight\""}, {"skip_fit_ridge", "1e-06"},
      {"hindsight_frames", "2"},        {"hindsight_next_weight", "0.5"}, {"hindsight_jitter_frames", "1"},
      {"skip_only", "true"}};
  for (const auto& [key, value] : other_values) {
    const std::string named = "rdpg." + key + " = " + value + ": this option was removed";
    RdpgConfig c = written;
    const std::string file = "[rdpg]\n" + old_file(key, value);
    const auto from_file = message([&] { apply_rdpg_table(c, file, "runs/old/rdpg.toml"); });
    EXPECT_EQ(from_file.find("runs/old/rdpg.toml: " + named), 0U) << from_file;
    EXPECT_NE(from_file.find("benchmarks/RESULTS.md"), std::string::npos) << from_file;
    const auto from_header = message([&] { check_retired_rdpg_keys(old_file(key, value), "runs/old/checkpoint.pt"); });
    EXPECT_EQ(from_header.find("runs/old/checkpoint.pt: " + named), 0U) << from_header;
    const auto from_override = message([&] { set_rdpg_key(c, key, value); });
    EXPECT_EQ(from_override.find(named), 0U) << from_override;
    EXPECT_EQ(c.to_toml(), written.to_toml());  // unchanged after the refusals
  }
  EXPECT_NE(message([&] { check_retired_rdpg_keys("twin_critics = \n", "bad.pt"); }).find("bad.pt: corrupt"),
            std::string::npos);
}

}  // namespace
}  // namespace aorl::rl
