// The evolution strategy of aorl es-tune: it lowers the closed-loop residual of a policy on an easy loop, tunes only
// the layers it is told to, and a rerun with one seed is bit-identical.

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "aorl/core/error.hpp"
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/es.hpp"
#include "aorl/rl/toy_environment.hpp"

namespace aorl::rl {
namespace {

// One axis, lag 1, a slow vibration (5 Hz, 0.5 lambda/D peak), 200-frame episodes.
ToyEnvironment easy_loop() {
  ToyEnvironmentParams p;
  p.axes = 1;
  p.lag_frames = 1;
  p.episode_length = 200;
  p.vibrations = {{0, 5.0, 0.5}};
  return ToyEnvironment(p);
}

// A small actor whose output layer is zero: it starts as the open loop.
RlPolicy open_loop_policy(bool skip = false) {
  NetworkConfig n;
  n.observation_size = 1;
  n.action_size = 1;
  n.lstm_size = 8;
  n.hidden_size = 8;
  n.actor_skip = skip;
  torch::manual_seed(7);
  Actor actor(n);
  torch::NoGradGuard no_grad;
  actor->out->weight.zero_();
  actor->out->bias.zero_();
  return RlPolicy(actor);
}

std::vector<torch::Tensor> copies(const std::vector<torch::Tensor>& parameters) {
  std::vector<torch::Tensor> out;
  for (const auto& p : parameters) out.push_back(p.detach().clone());
  return out;
}

bool all_equal(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!torch::equal(a[i], b[i].detach())) return false;
  }
  return true;
}

EsConfig small_config() {
  EsConfig c;
  c.pairs = 8;
  c.sigma = 0.02;
  c.learning_rate = 0.02;
  c.eval_episodes = 4;
  return c;
}

TEST(EvolutionStrategy, LowersTheResidualOfAnOpenLoopPolicy) {
  ToyEnvironment env = easy_loop();
  RlPolicy policy = open_loop_policy();
  EsTuner tuner(policy, env, small_config());
  const double start = tuner.validate();
  for (int k = 0; k < 60; ++k) tuner.step();
  const double tuned = tuner.validate();
  std::printf("open loop %.4f lambda/D, after 60 iterations %.4f\n", start, tuned);
  // The open loop leaves the vibration's 0.35 lambda/D RMS; an integrator-like readout of the LSTM removes most.
  EXPECT_NEAR(start, 0.5 / std::sqrt(2.0), 0.02);
  EXPECT_LT(tuned, 0.5 * start);
}

TEST(EvolutionStrategy, TunesOnlyTheChosenLayersAndRerunsBitIdentically) {
  ToyEnvironment env = easy_loop();
  RlPolicy a = open_loop_policy();
  RlPolicy b = open_loop_policy();
  const auto lstm_before = copies(a.actor()->lstm->parameters());
  const auto fc_before = copies(a.actor()->fc->parameters());
  EsConfig c = small_config();
  c.layers = EsLayers::kOutput;
  EsTuner ta(a, env, c), tb(b, env, c);
  EXPECT_EQ(ta.dimension(), 8 + 1);
  for (int k = 0; k < 3; ++k) {
    const EsIteration ia = ta.step();
    const EsIteration ib = tb.step();
    EXPECT_EQ(ia.rms, ib.rms);
    EXPECT_GT(ia.step_norm, 0.0);
  }
  EXPECT_TRUE(all_equal(lstm_before, a.actor()->lstm->parameters()));
  EXPECT_TRUE(all_equal(fc_before, a.actor()->fc->parameters()));
  EXPECT_FALSE(all_equal(copies(b.actor()->out->parameters()), open_loop_policy().actor()->out->parameters()));
  EXPECT_TRUE(all_equal(copies(a.actor()->parameters()), b.actor()->parameters()));

  c.seed = 2;  // another seed takes other directions
  RlPolicy other = open_loop_policy();
  EsTuner t2(other, env, c);
  for (int k = 0; k < 3; ++k) t2.step();
  EXPECT_FALSE(all_equal(copies(a.actor()->out->parameters()), other.actor()->out->parameters()));
}

TEST(EvolutionStrategy, TheOutputLayersIncludeTheSkipPath) {
  ToyEnvironment env = easy_loop();
  RlPolicy policy = open_loop_policy(true);
  const auto fc_before = copies(policy.actor()->fc->parameters());
  EsConfig c = small_config();
  c.layers = EsLayers::kOutput;
  EsTuner tuner(policy, env, c);
  EXPECT_EQ(tuner.dimension(), 8 + 1 + 2);  // out, and the skip path's weights on o_t and a_{t-1}
  for (int k = 0; k < 3; ++k) tuner.step();
  EXPECT_GT(policy.actor()->skip->weight.abs().sum().item<double>(), 0.0);
  EXPECT_TRUE(all_equal(fc_before, policy.actor()->fc->parameters()));
  c.layers = EsLayers::kHead;
  RlPolicy head = open_loop_policy(true);
  EXPECT_EQ(EsTuner(head, env, c).dimension(), 8 * 8 + 8 + 8 + 1 + 2);
}

TEST(EvolutionStrategy, TheTunedPolicyIsWrittenAndLoadsBack) {
  ToyEnvironment env = easy_loop();
  RlPolicy policy = open_loop_policy();
  EsTuner tuner(policy, env, small_config());
  for (int k = 0; k < 5; ++k) tuner.step();
  const double tuned = tuner.validate();
  const auto dir = std::filesystem::temp_directory_path() / "aorl_es_policy_test";
  std::filesystem::remove_all(dir);
  write_policy(dir, *policy.actor(), policy.network().describe(), "", nullptr);
  RlPolicy loaded = RlPolicy::load(dir);
  EXPECT_EQ(evaluate_rms(env, loaded, tuner.validation_seeds()), tuned);
  std::filesystem::remove_all(dir);
}

TEST(EvolutionStrategy, BadSettingsAreClearErrors) {
  ToyEnvironment env = easy_loop();
  RlPolicy policy = open_loop_policy();
  EsConfig c;
  c.pairs = 0;
  EXPECT_THROW(
      {
        try {
          EsTuner(policy, env, c);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("es.pairs = 0"), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
  try {
    parse_es_layers("lstm", "--layers");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--layers = 'lstm': expected output, head or all"), std::string::npos);
  }
}

}  // namespace
}  // namespace aorl::rl
