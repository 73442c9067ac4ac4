// Parity of the torch-free runtime with the LibTorch actor: the same closed-loop inputs into both, 10,000 steps of
// the tip/tilt loop on the vibrations preset, every command within 1e-5.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <ostream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "aorl/config/scenario.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/export.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rt/controller.hpp"
#include "aorl/rt/model.hpp"
#include "aorl/rt/policy.hpp"
#include "../support/rt_print.hpp"

namespace aorl::rl {

// GoogleTest prints the gate of a parametrised test by its name.
inline void PrintTo(GateActivation activation, std::ostream* os) { *os << to_string(activation); }

namespace {

namespace fs = std::filesystem;

NetworkConfig paper_network(GateActivation gate, double output_init) {
  NetworkConfig n;  // obs 2, act 2, LSTM 64, FC 64, limit 1 rad: the paper's
  n.gate_activation = gate;
  n.output_init = output_init;
  return n;
}

struct Parity {
  double max_abs_diff = 0.0;
  std::size_t steps = 0;
  double observation_rms = 0.0;  // to show the inputs were not trivial
  double command_rms = 0.0;
};

// Runs `steps` closed-loop frames driven by the torch actor; at each frame both controllers get the same
// (o_t, a_{t-1}), with a_{t-1} the command the environment applied. Both are reset at each episode start.
Parity closed_loop_parity(Actor actor, const rt::Model& model, std::size_t steps) {
  RlPolicy torch_policy(actor);
  rt::Policy runtime(model);
  loop::TipTiltEnvironment env(config::load_scenario("vibrations"));
  Parity p;
  Eigen::VectorXd action(2), previous = Eigen::VectorXd::Zero(2), observation = env.reset(1);
  float obs[2], prev[2], cmd[2];
  double obs2 = 0.0, cmd2 = 0.0;
  std::uint64_t episode = 1;
  for (std::size_t t = 0; t < steps; ++t) {
    torch_policy.act(observation, previous, action);
    for (int k = 0; k < 2; ++k) {
      obs[k] = static_cast<float>(observation[k]);
      prev[k] = static_cast<float>(previous[k]);
    }
    EXPECT_EQ(runtime.step(obs, prev, cmd), rt::Status::kOk) << t;
    for (int k = 0; k < 2; ++k) {
      p.max_abs_diff = std::max(p.max_abs_diff, std::abs(action[k] - double{cmd[k]}));
      obs2 += observation[k] * observation[k];
      cmd2 += action[k] * action[k];
    }
    const loop::Step& s = env.step(action);
    previous = s.applied;
    observation = s.observation;
    ++p.steps;
    if (s.done) {
      observation = env.reset(++episode);
      previous.setZero();
      torch_policy.reset();
      runtime.reset();
    }
  }
  p.observation_rms = std::sqrt(obs2 / (2.0 * static_cast<double>(steps)));
  p.command_rms = std::sqrt(cmd2 / (2.0 * static_cast<double>(steps)));
  return p;
}

class RtParity : public ::testing::TestWithParam<std::tuple<GateActivation, double>> {};

TEST_P(RtParity, TenThousandClosedLoopSteps) {
  const auto [gate, output_init] = GetParam();
  torch::manual_seed(20241213);
  Actor actor(paper_network(gate, output_init));
  actor->eval();
  // Through the file bytes, as a real-time controller would get it.
  const rt::Model model = rt::decode(rt::encode(to_runtime_model(actor)));
  const Parity p = closed_loop_parity(actor, model, 10000);
  EXPECT_EQ(p.steps, 10000u);
  EXPECT_LT(p.max_abs_diff, 1e-5) << to_string(gate) << " output_init " << output_init;
  EXPECT_GT(p.observation_rms, 0.05);  // the loop moved: real inputs, not zeros
  EXPECT_GT(p.command_rms, 1e-4);
  RecordProperty("max_abs_diff", std::to_string(p.max_abs_diff));
  std::printf("parity %s output_init=%g: max |torch - rt| = %.3g rad over %zu steps (obs RMS %.3f, cmd RMS %.4f)\n",
              to_string(gate).c_str(), output_init, p.max_abs_diff, p.steps, p.observation_rms, p.command_rms);
}

INSTANTIATE_TEST_SUITE_P(Gates, RtParity,
                         ::testing::Combine(::testing::Values(GateActivation::kHardSigmoidKeras,
                                                              GateActivation::kHardSigmoidTorch,
                                                              GateActivation::kSigmoid),
                                            ::testing::Values(0.0, 3e-3)));

// An actor that scales its inputs (the lab presets: o / 0.05 lambda/D, a / 0.16 rad): the runtime applies the same
// multipliers, through its input_scale fields, and the architecture line round-trips.
TEST(RtParityScaled, InputScalingMatches) {
  torch::manual_seed(7);
  NetworkConfig n = paper_network(GateActivation::kHardSigmoidKeras, 0.0);
  n.observation_scale = 0.2;
  n.action_scale = 0.5;
  EXPECT_EQ(NetworkConfig::parse(n.describe()).describe(), n.describe());
  EXPECT_THAT(n.describe(), ::testing::HasSubstr("obs_scale=0.2 act_scale=0.5"));
  Actor actor(n);
  actor->eval();
  const rt::Model model = rt::decode(rt::encode(to_runtime_model(actor)));
  EXPECT_FLOAT_EQ(model.input_scale[0], 5.0f);
  EXPECT_FLOAT_EQ(model.input_scale[3], 2.0f);
  const Parity p = closed_loop_parity(actor, model, 2000);
  EXPECT_LT(p.max_abs_diff, 1e-5);
  EXPECT_GT(p.command_rms, 1e-4);
  // The scaling is applied: the same weights without it give other commands.
  Actor unscaled(paper_network(GateActivation::kHardSigmoidKeras, 0.0));
  torch::NoGradGuard no_grad;
  for (std::size_t i = 0; i < unscaled->parameters().size(); ++i) {
    unscaled->parameters()[i].copy_(actor->parameters()[i]);
  }
  RlPolicy a(actor), b(unscaled);
  Eigen::VectorXd o(2), prev = Eigen::VectorXd::Zero(2), ca(2), cb(2);
  o << 0.3, -0.2;
  a.act(o, prev, ca);
  b.act(o, prev, cb);
  EXPECT_GT((ca - cb).cwiseAbs().maxCoeff(), 1e-6);
}

// The runtime format has no pseudo-open-loop inputs: exporting such an actor is an error that says so.
TEST(RtExport, RefusesPseudoOpenLoopInputs) {
  NetworkConfig n;
  n.observation_size = 2;
  n.action_size = 2;
  n.lstm_size = 4;
  n.hidden_size = 3;
  n.command_history = 2;
  n.command_integral = true;
  n.pseudo_open_loop = 3;
  Actor actor(n);
  try {
    static_cast<void>(to_runtime_model(actor, ""));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pseudo-open-loop"), std::string::npos) << e.what();
  }
}

TEST(RtExport, RefusesEpisodeSegments) {
  NetworkConfig n;
  n.observation_size = 2;
  n.action_size = 2;
  n.lstm_size = 4;
  n.hidden_size = 3;
  n.input_segments = {100};
  Actor actor(n);
  try {
    static_cast<void>(to_runtime_model(actor, ""));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rdpg.input_segments = [100]"), std::string::npos) << e.what();
  }
}

TEST(RtExport, ModelMatchesTheActorsArchitecture) {
  torch::manual_seed(3);
  NetworkConfig n;
  n.observation_size = 3;
  n.action_size = 2;
  n.lstm_size = 8;
  n.hidden_size = 5;
  n.action_limit = 0.4;
  n.gate_activation = GateActivation::kHardSigmoidTorch;
  Actor actor(n);
  const rt::Model m = to_runtime_model(actor, "unit test");
  EXPECT_EQ(m.observation_size, 3u);
  EXPECT_EQ(m.action_size, 2u);
  EXPECT_EQ(m.lstm_size, 8u);
  EXPECT_EQ(m.hidden_size, 5u);
  EXPECT_EQ(m.gate, rt::Gate::kHardSigmoidTorch);
  EXPECT_EQ(m.description, n.describe() + "\nunit test");
  EXPECT_EQ(m.output_scale, std::vector<float>(2, 0.4f));
  EXPECT_EQ(m.w_input.size(), 4u * 8u * 5u);
  // Row 8 of w_input (the forget block's first row) lands where the runtime expects it.
  EXPECT_EQ(m.w_input[8 * 5 + 2], actor->lstm->w_input[8][2].item<float>());
  EXPECT_EQ(m.bias[8], 1.0f);  // Keras unit forget bias

  // A short sequence with 3 observations also matches.
  RlPolicy torch_policy(actor);
  rt::PolicyController runtime(m);
  Eigen::VectorXd o(3), prev = Eigen::VectorXd::Zero(2), a(2), b(2);
  for (int t = 0; t < 200; ++t) {
    o << std::sin(0.1 * t), std::cos(0.07 * t), 0.3;
    torch_policy.act(o, prev, a);
    runtime.act(o, prev, b);
    EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-5) << t;
    prev = a;
  }
}

// A command history travels in the file (format version 2), with the command integral too (version 3) and with
// an input memory (version 4), with the actor's skip path too (version 5) and with older observations (version 6), and
// the runtime keeps the older commands, their sum, the older observations and the averages and adds the skip path as
// the torch policy does, input scaling included.
enum class StateExtras { kHistory, kIntegral, kMemory, kSkip, kObservations };

class RtExportCommands : public ::testing::TestWithParam<StateExtras> {};

TEST_P(RtExportCommands, MatchTheTorchPolicy) {
  torch::manual_seed(4);
  NetworkConfig n;
  n.lstm_size = 16;
  n.hidden_size = 8;
  n.action_limit = 0.5;
  n.command_history = 3;
  n.command_integral = GetParam() != StateExtras::kHistory;
  if (GetParam() >= StateExtras::kMemory) n.input_memory = {5, 40};
  n.actor_skip = GetParam() >= StateExtras::kSkip;
  n.observation_history = GetParam() == StateExtras::kObservations ? 4 : 1;
  n.observation_scale = 0.5;
  n.action_scale = 0.2;
  n.output_init = 0.5;  // commands large enough for the history to matter
  Actor actor(n);
  if (n.actor_skip) {
    torch::NoGradGuard no_grad;
    actor->skip->weight.uniform_(-0.5, 0.5);
  }
  const rt::Model m = rt::decode(rt::encode(to_runtime_model(actor)));
  EXPECT_EQ(m.skip_weight.size(), n.actor_skip ? static_cast<std::size_t>(2 * n.input_size()) : 0u);
  EXPECT_EQ(m.command_history, 3u);
  EXPECT_EQ(m.command_integral, n.command_integral);
  EXPECT_EQ(std::vector<std::int64_t>(m.input_memory.begin(), m.input_memory.end()), n.input_memory);
  EXPECT_EQ(rt::format_version(m), 2u + static_cast<unsigned>(GetParam()));
  EXPECT_EQ(static_cast<std::int64_t>(m.input_size()), n.input_size());
  RlPolicy torch_policy(actor);
  rt::PolicyController runtime(m);
  Eigen::VectorXd o(2), prev = Eigen::VectorXd::Zero(2), a(2), b(2);
  double largest = 0.0;
  for (int episode = 0; episode < 2; ++episode) {
    torch_policy.reset();
    runtime.reset();
    prev.setZero();
    for (int t = 0; t < 150; ++t) {
      o << 0.3 * std::sin(0.1 * t + episode), 0.2 * std::cos(0.07 * t);
      torch_policy.act(o, prev, a);
      runtime.act(o, prev, b);
      EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-5) << episode << " " << t;
      largest = std::max(largest, a.cwiseAbs().maxCoeff());
      prev = a;
    }
  }
  EXPECT_GT(largest, 1e-2);
}

INSTANTIATE_TEST_SUITE_P(StateExtrasAndSkip, RtExportCommands,
                         ::testing::Values(StateExtras::kHistory, StateExtras::kIntegral, StateExtras::kMemory,
                                           StateExtras::kSkip, StateExtras::kObservations));

TEST(RtExport, PolicyDirectoryToRuntimeFile) {
  const fs::path dir = fs::temp_directory_path() / ("aorl_rt_export_" + std::to_string(std::random_device{}()));
  fs::create_directories(dir / "policy");
  torch::manual_seed(8);
  const NetworkConfig n = paper_network(GateActivation::kHardSigmoidKeras, 0.0);
  Actor actor(n);
  {
    torch::serialize::OutputArchive archive;
    write_header(archive, {kPolicyKind, kPolicyFormatVersion, n.describe(), ""});
    torch::serialize::OutputArchive sub;
    actor->save(sub);
    archive.write("actor", sub);
    save_archive(archive, dir / "policy" / kPolicyFile);
  }
  const fs::path written = export_policy(dir / "policy");
  EXPECT_EQ(written, dir / "policy" / kRuntimePolicyFile);
  const rt::Model from_file = rt::load(written);
  const rt::Model direct = to_runtime_model(actor);
  EXPECT_EQ(from_file.w_input, direct.w_input);
  EXPECT_EQ(from_file.w_recurrent, direct.w_recurrent);
  EXPECT_EQ(from_file.out_weight, direct.out_weight);
  EXPECT_THAT(from_file.description, ::testing::HasSubstr("exported from"));
  EXPECT_EQ(export_policy(dir / "policy" / kPolicyFile, dir / "other.aorlrt"), dir / "other.aorlrt");
  EXPECT_TRUE(fs::exists(dir / "other.aorlrt"));
  EXPECT_THROW(export_policy(dir / "missing"), Error);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace aorl::rl
