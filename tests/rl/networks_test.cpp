#include "aorl/rl/networks.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"

namespace aorl::rl {
namespace {

NetworkConfig small(std::int64_t obs = 2, std::int64_t act = 3) {
  NetworkConfig c;
  c.observation_size = obs;
  c.action_size = act;
  c.lstm_size = 8;
  c.hidden_size = 6;
  c.action_limit = 0.7;
  return c;
}

TEST(GateActivation, MatchesTheDocumentedFormulas) {
  auto x = torch::linspace(-5.0, 5.0, 41, torch::kFloat64);
  auto keras = gate(x, GateActivation::kHardSigmoidKeras);
  auto torch_hard = gate(x, GateActivation::kHardSigmoidTorch);
  auto sigmoid = gate(x, GateActivation::kSigmoid);
  for (int i = 0; i < 41; ++i) {
    const double v = x[i].item<double>();
    EXPECT_NEAR(keras[i].item<double>(), std::clamp(0.2 * v + 0.5, 0.0, 1.0), 1e-12) << v;
    EXPECT_NEAR(torch_hard[i].item<double>(), std::clamp(v / 6.0 + 0.5, 0.0, 1.0), 1e-12) << v;
    EXPECT_NEAR(sigmoid[i].item<double>(), 1.0 / (1.0 + std::exp(-v)), 1e-12) << v;
  }
  EXPECT_EQ(parse_gate_activation("hard_sigmoid_torch"), GateActivation::kHardSigmoidTorch);
  EXPECT_THROW(parse_gate_activation("relu"), Error);
}

TEST(LstmCell, HandComputedStepMatches) {
  // One step against the formulas written out: blocks [i; f; o; g] of z = x W^T + h U^T + b.
  torch::manual_seed(3);
  LstmCell cell(3, 4, GateActivation::kHardSigmoidKeras);
  auto x = torch::randn({2, 3});
  LstmState s{torch::randn({2, 4}), torch::randn({2, 4})};
  auto next = cell->step(x, s);
  auto z = torch::matmul(x, cell->w_input.t()) + torch::matmul(s.h, cell->w_recurrent.t()) + cell->bias;
  auto hs = [](const torch::Tensor& v) { return torch::clamp(0.2 * v + 0.5, 0.0, 1.0); };
  auto i = hs(z.slice(1, 0, 4)), f = hs(z.slice(1, 4, 8)), o = hs(z.slice(1, 8, 12));
  auto g = torch::tanh(z.slice(1, 12, 16));
  auto c = f * s.c + i * g;
  auto h = o * torch::tanh(c);
  EXPECT_TRUE(torch::allclose(next.c, c, 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(next.h, h, 1e-5, 1e-6));
}

TEST(LstmCell, KerasInitialisation) {
  torch::manual_seed(1);
  LstmCell cell(4, 16, GateActivation::kSigmoid);
  // Forget-gate bias 1, others 0; recurrent matrix with orthonormal columns.
  EXPECT_TRUE(torch::all(cell->bias.slice(0, 16, 32) == 1.0).item<bool>());
  EXPECT_EQ(cell->bias.slice(0, 0, 16).abs().sum().item<double>(), 0.0);
  EXPECT_EQ(cell->bias.slice(0, 32, 64).abs().sum().item<double>(), 0.0);
  auto u = cell->w_recurrent;
  EXPECT_TRUE(torch::allclose(torch::matmul(u.t(), u), torch::eye(16), 1e-4, 1e-5));
  const double limit = std::sqrt(6.0 / (4 + 64));
  EXPECT_LE(cell->w_input.abs().max().item<double>(), limit);
}

TEST(LstmCell, SequenceEqualsSteps) {
  torch::manual_seed(2);
  LstmCell cell(3, 5, GateActivation::kHardSigmoidTorch);
  auto x = torch::randn({7, 4, 3});
  auto state = cell->zero_state(4);
  auto out = cell->forward(x, state);
  ASSERT_EQ(out.sizes(), (std::vector<std::int64_t>{7, 4, 5}));
  auto s = cell->zero_state(4);
  for (int t = 0; t < 7; ++t) {
    s = cell->step(x[t], s);
    EXPECT_TRUE(torch::allclose(out[t], s.h, 1e-5, 1e-6)) << t;
  }
  EXPECT_TRUE(torch::allclose(state.h, s.h, 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(state.c, s.c, 1e-5, 1e-6));
}

TEST(LstmCell, KeepMaskStartsPaddedSequencesFromZero) {
  // Sequence 0 is padded with 3 steps of garbage on the left; its state must equal running the real part from zero.
  torch::manual_seed(4);
  LstmCell cell(2, 3, GateActivation::kHardSigmoidKeras);
  auto x = torch::randn({6, 2, 2});
  auto keep = torch::ones({6, 2, 1});
  keep.slice(0, 0, 3).select(1, 0).fill_(0.0);
  auto state = cell->zero_state(2);
  cell->forward(x, state, keep);
  auto ref = cell->zero_state(1);
  cell->forward(x.slice(0, 3, 6).slice(1, 0, 1), ref);
  EXPECT_TRUE(torch::allclose(state.h.slice(0, 0, 1), ref.h, 1e-5, 1e-6));
  auto full = cell->zero_state(1);
  cell->forward(x.slice(1, 1, 2), full);
  EXPECT_TRUE(torch::allclose(state.h.slice(0, 1, 2), full.h, 1e-5, 1e-6));
}

TEST(Actor, ShapesBoundsAndSingleStep) {
  torch::manual_seed(5);
  Actor actor(small());
  auto x = 10.0 * torch::randn({5, 4, 5});
  auto state = actor->lstm->zero_state(4);
  auto a = actor->forward(x, state);
  ASSERT_EQ(a.sizes(), (std::vector<std::int64_t>{5, 4, 3}));
  EXPECT_LE(a.abs().max().item<double>(), 0.7);
  auto s = actor->lstm->zero_state(4);
  for (int t = 0; t < 5; ++t) EXPECT_TRUE(torch::allclose(actor->step(x[t], s), a[t], 1e-5, 1e-6));
}

TEST(Critic, FeaturesDoNotDependOnTheAction) {
  torch::manual_seed(6);
  Critic critic(small(1, 2));
  auto x = torch::randn({4, 3, 3});
  auto a1 = torch::randn({4, 3, 2});
  auto a2 = torch::randn({4, 3, 2});
  auto s1 = critic->lstm->zero_state(3), s2 = critic->lstm->zero_state(3);
  auto q1 = critic->forward(x, a1, s1);
  auto q2 = critic->forward(x, a2, s2);
  ASSERT_EQ(q1.sizes(), (std::vector<std::int64_t>{4, 3, 1}));
  EXPECT_TRUE(torch::equal(s1.h, s2.h));
  EXPECT_FALSE(torch::allclose(q1, q2));
  auto s3 = critic->lstm->zero_state(3);
  EXPECT_TRUE(torch::allclose(critic->head(critic->features(x, s3), a1), q1));
}

TEST(Networks, OutputLayerInitialisation) {
  auto c = small();
  c.output_init = 3e-3;
  torch::manual_seed(7);
  Actor actor(c);
  Critic critic(c);
  for (auto* p : {&actor->out->weight, &actor->out->bias, &critic->out->weight, &critic->out->bias}) {
    EXPECT_LE(p->abs().max().item<double>(), 3e-3);
    EXPECT_GT(p->abs().max().item<double>(), 0.0);
  }
  c.output_init = 0.0;
  Actor keras(c);
  EXPECT_EQ(keras->out->bias.abs().sum().item<double>(), 0.0);
  EXPECT_GT(keras->out->weight.abs().max().item<double>(), 3e-3);
}

TEST(Networks, SoftAndHardUpdate) {
  torch::manual_seed(8);
  Actor a(small()), b(small());
  std::vector<torch::Tensor> before;
  for (const auto& p : b->parameters()) before.push_back(p.detach().clone());
  soft_update(*b, *a, 0.25);
  auto pa = a->parameters(), pb = b->parameters();
  for (std::size_t i = 0; i < pa.size(); ++i) {
    EXPECT_TRUE(torch::allclose(pb[i], 0.25 * pa[i] + 0.75 * before[i], 1e-6, 1e-7)) << i;
  }
  hard_update(*b, *a);
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pb[i], pa[i]));
}

TEST(NetworkConfig, DescribeParsesBack) {
  auto c = small();
  c.gate_activation = GateActivation::kSigmoid;
  c.action_limit = 0.123456789;
  auto p = NetworkConfig::parse(c.describe());
  EXPECT_EQ(p.describe(), c.describe());
  EXPECT_EQ(p.action_limit, c.action_limit);
  EXPECT_THROW(NetworkConfig::parse("obs=2 act=2"), Error);
  EXPECT_THROW(NetworkConfig::parse("obs=x act=2 lstm=64 fc=64 gate=sigmoid limit=1"), Error);
}

TEST(NetworkConfig, CommandHistoryWidensTheInputAndIsPartOfTheArchitecture) {
  auto c = small(2, 3);
  const std::string paper = c.describe();
  EXPECT_EQ(paper.find("hist"), std::string::npos);  // files of the paper's state read as before
  EXPECT_EQ(c.input_size(), 2 + 3);
  c.command_history = 4;
  c.observation_scale = 0.05;
  c.action_scale = 0.2;
  EXPECT_EQ(c.input_size(), 2 + 4 * 3);
  EXPECT_NE(c.describe(), paper);
  const auto p = NetworkConfig::parse(c.describe());
  EXPECT_EQ(p.command_history, 4);
  EXPECT_EQ(p.describe(), c.describe());
  EXPECT_THROW(NetworkConfig::parse(paper + " hist=1"), Error);  // not the canonical form
  // Every past command is scaled as an action.
  Actor actor(c);
  const auto scale = actor->lstm->input_scale;
  ASSERT_EQ(scale.numel(), 14);
  EXPECT_FLOAT_EQ(scale[1].item<float>(), 20.0F);
  for (int k = 2; k < 14; ++k) EXPECT_FLOAT_EQ(scale[k].item<float>(), 5.0F) << k;
  c.command_history = 0;
  EXPECT_THROW(Actor{c}, Error);
}

TEST(CommandHistory, HoldsTheLastCommandsNewestFirst) {
  CommandHistory h(2, 3);
  std::vector<float> out(6, -1.0F);
  h.write(out.data());
  EXPECT_EQ(out, std::vector<float>(6, 0.0F));
  h.push(std::vector<double>{1, 2});
  h.push(std::vector<double>{3, 4});
  h.write(out.data());
  EXPECT_EQ(out, (std::vector<float>{3, 4, 1, 2, 0, 0}));
  h.push(std::vector<double>{5, 6});
  h.push(std::vector<double>{7, 8});
  h.write(out.data());
  EXPECT_EQ(out, (std::vector<float>{7, 8, 5, 6, 3, 4}));
  h.clear();
  h.write(out.data());
  EXPECT_EQ(out, std::vector<float>(6, 0.0F));
}

TEST(CommandHistory, WithTheIntegralAlsoHoldsTheSumSinceTheLastClear) {
  NetworkConfig c;
  c.action_size = 2;
  c.command_history = 2;
  c.command_integral = true;
  CommandHistory h(c);
  std::vector<float> out(6, -1.0F);
  h.write(out.data());
  EXPECT_EQ(out, std::vector<float>(6, 0.0F));
  for (double a : {1.0, 2.0, 4.0}) h.push(std::vector<double>{a, -10 * a});
  h.write(out.data());
  EXPECT_EQ(out, (std::vector<float>{4, -40, 2, -20, 7, -70}));  // a_{t-1}, a_{t-2}, then a_0 + a_1 + a_2
  h.clear();
  h.push(std::vector<double>{0.5, 0.25});
  h.write(out.data());
  EXPECT_EQ(out, (std::vector<float>{0.5F, 0.25F, 0, 0, 0.5F, 0.25F}));
}

TEST(NetworkConfig, TheCommandIntegralWidensTheInputAndIsPartOfTheArchitecture) {
  auto c = small(2, 3);
  c.command_history = 2;
  const std::string without = c.describe();
  c.command_integral = true;
  c.action_scale = 0.25;
  EXPECT_EQ(c.input_size(), 2 + (2 + 1) * 3);
  EXPECT_NE(c.describe().find(" integral=1"), std::string::npos) << c.describe();
  const auto p = NetworkConfig::parse(c.describe());
  EXPECT_TRUE(p.command_integral);
  EXPECT_EQ(p.describe(), c.describe());
  EXPECT_FALSE(NetworkConfig::parse(without).command_integral);
  EXPECT_THROW(NetworkConfig::parse(without + " integral=0"), Error);  // not the canonical form
  // The sum is scaled as an action.
  Actor actor(c);
  const auto scale = actor->lstm->input_scale;
  ASSERT_EQ(scale.numel(), 11);
  for (int k = 2; k < 11; ++k) EXPECT_FLOAT_EQ(scale[k].item<float>(), 4.0F) << k;
}

// z_t / m_t / w_t of InputMemory: a weighted mean of the frames since the last clear(), newest weight alpha times
// (1 - alpha)^(t - k) for frame k, normalised.
TEST(InputMemory, AveragesTheObservationAndTheIntegralWithExponentialWeightsSinceTheLastClear) {
  NetworkConfig c = small(1, 1);
  c.command_history = 2;
  c.command_integral = true;
  c.input_memory = {1, 4, 1000};
  ASSERT_EQ(c.recent_input_size(), 1 + 3);
  ASSERT_EQ(c.input_size(), 4 + 3 * 2);
  InputMemory memory(c);
  // Row layout (o, a_{t-1}, a_{t-2}, u_{t-1}, then m_1(o), m_1(u), m_4(o), m_4(u), m_1000(o), m_1000(u)).
  const std::vector<std::pair<float, float>> frames{{2.0F, 0.0F}, {-1.0F, 0.5F}, {4.0F, 3.0F}, {0.25F, -2.0F}};
  for (int pass = 0; pass < 2; ++pass) {  // the second after clear(): the same values
    for (std::size_t t = 0; t < frames.size(); ++t) {
      std::vector<float> x(10, -99.0F);
      x[0] = frames[t].first;
      x[1] = 7.0F;  // commands, not averaged
      x[2] = 8.0F;
      x[3] = frames[t].second;
      memory.apply(x.data());
      EXPECT_EQ(x[1], 7.0F);
      EXPECT_EQ(x[3], frames[t].second);
      EXPECT_EQ(x[4], frames[t].first) << "tau = 1 is the frame itself";
      EXPECT_EQ(x[5], frames[t].second);
      for (const auto& [column, tau] : {std::pair{6, 4.0}, std::pair{8, 1000.0}}) {
        double weighted_o = 0.0, weighted_u = 0.0, total = 0.0;
        for (std::size_t k = 0; k <= t; ++k) {
          const double w = std::pow(1.0 - 1.0 / tau, static_cast<double>(t - k));
          weighted_o += w * frames[k].first;
          weighted_u += w * frames[k].second;
          total += w;
        }
        EXPECT_NEAR(x[column], weighted_o / total, 1e-5) << "tau " << tau << " frame " << t;
        EXPECT_NEAR(x[column + 1], weighted_u / total, 1e-5) << "tau " << tau << " frame " << t;
      }
    }
    memory.clear();
  }
  // A constant input is its own average from the first frame on, for any time constant.
  InputMemory constant(c);
  for (int t = 0; t < 50; ++t) {
    std::vector<float> x{0.3F, 0, 0, -0.7F, 0, 0, 0, 0, 0, 0};
    constant.apply(x.data());
    for (int k : {4, 6, 8}) EXPECT_FLOAT_EQ(x[k], 0.3F);
    for (int k : {5, 7, 9}) EXPECT_FLOAT_EQ(x[k], -0.7F);
  }
}

TEST(NetworkConfig, TheInputMemoryWidensTheInputAndIsPartOfTheArchitecture) {
  auto c = small(2, 2);
  c.command_integral = true;
  const std::string without = c.describe();
  c.input_memory = {10, 100, 1000};
  c.observation_scale = 0.5;
  c.action_scale = 0.25;
  EXPECT_EQ(c.input_size(), 2 + 2 * 2 + 3 * 4);
  EXPECT_NE(c.describe().find(" memory=10,100,1000"), std::string::npos) << c.describe();
  const auto p = NetworkConfig::parse(c.describe());
  EXPECT_EQ(p.input_memory, c.input_memory);
  EXPECT_EQ(p.describe(), c.describe());
  EXPECT_TRUE(NetworkConfig::parse(without).input_memory.empty());
  EXPECT_THROW(NetworkConfig::parse(without + " memory="), Error);
  EXPECT_THROW(NetworkConfig::parse(without + " memory=10,,100"), Error);
  // The averages of o are scaled as observations, those of u as actions.
  Actor actor(c);
  const auto scale = actor->lstm->input_scale;
  ASSERT_EQ(scale.numel(), 18);
  for (int k = 0; k < 3; ++k) {
    const int base = 6 + 4 * k;
    for (int i = 0; i < 2; ++i) EXPECT_FLOAT_EQ(scale[base + i].item<float>(), 2.0F) << base + i;
    for (int i = 2; i < 4; ++i) EXPECT_FLOAT_EQ(scale[base + i].item<float>(), 4.0F) << base + i;
  }
  // A time constant below one frame, or averages of a command integral the state does not hold, are refused.
  auto bad = c;
  bad.input_memory = {10, 0};
  EXPECT_THROW(Actor{bad}, Error);
  bad = c;
  bad.command_integral = false;
  EXPECT_THROW(Actor{bad}, Error);
}

TEST(Actor, TheSkipPathAddsALinearMapOfTheScaledInputsInsideTheTanh) {
  auto c = small(2, 2);
  c.command_integral = true;
  c.input_memory = {10};
  c.observation_scale = 0.5;
  c.action_scale = 0.25;
  const std::string without = c.describe();
  c.actor_skip = true;
  EXPECT_EQ(c.describe(), without + " skip=1");
  EXPECT_TRUE(NetworkConfig::parse(c.describe()).actor_skip);
  EXPECT_FALSE(NetworkConfig::parse(without).actor_skip);
  EXPECT_THROW(NetworkConfig::parse(without + " skip=1 skip=1"), Error);
  EXPECT_FALSE(Actor(small(2, 2))->skip);  // the paper's actor has none

  torch::manual_seed(4);
  Actor actor(c);
  ASSERT_TRUE(actor->skip);
  EXPECT_EQ(actor->skip->weight.sizes(), (std::vector<std::int64_t>{2, c.input_size()}));
  EXPECT_EQ(actor->skip->weight.abs().sum().item<double>(), 0.0);  // zero at initialisation
  const auto x = torch::randn({5, 3, c.input_size()});
  LstmState s0 = actor->lstm->zero_state(3);
  const auto h = actor->lstm->forward(x, s0);
  LstmState s1 = actor->lstm->zero_state(3);
  EXPECT_TRUE(torch::allclose(actor->forward(x, s1), 0.7 * torch::tanh(actor->nonlinear(h)), 1e-5, 1e-7));

  {
    torch::NoGradGuard no_grad;
    actor->skip->weight.copy_(torch::randn({2, c.input_size()}));
  }
  // S reads the inputs as the LSTM reads them: o / observation_scale, commands and averages of u / action_scale.
  const auto scaled = x * actor->lstm->input_scale;
  EXPECT_FLOAT_EQ(actor->lstm->input_scale[0].item<float>(), 2.0F);
  const auto expected = 0.7 * torch::tanh(actor->nonlinear(h) + torch::matmul(scaled, actor->skip->weight.t()));
  LstmState s2 = actor->lstm->zero_state(3);
  const auto sequence = actor->forward(x, s2);
  EXPECT_TRUE(torch::allclose(sequence, expected, 1e-5, 1e-6));
  LstmState s3 = actor->lstm->zero_state(3);
  for (int t = 0; t < 5; ++t) EXPECT_TRUE(torch::allclose(actor->step(x[t], s3), sequence[t], 1e-5, 1e-6)) << t;
}

TEST(InputRows, OlderObservationsFollowTheCommandsNewestFirstWithZerosBeforeTheStart) {
  auto c = small(2, 2);
  c.command_history = 2;
  c.command_integral = true;
  c.observation_history = 3;
  c.input_memory = {4};
  c.observation_scale = 0.5;
  c.action_scale = 0.25;
  EXPECT_EQ(c.recent_input_size(), 2 + 3 * 2 + 2 * 2);
  EXPECT_EQ(c.input_size(), 12 + 4);
  EXPECT_NE(c.describe().find(" obs_hist=3"), std::string::npos) << c.describe();
  EXPECT_EQ(NetworkConfig::parse(c.describe()).observation_history, 3);
  EXPECT_EQ(small(2, 2).describe().find("obs_hist"), std::string::npos);  // the paper's o_t only
  InputRows rows(c);
  std::vector<float> x(static_cast<std::size_t>(c.input_size()));
  const std::vector<std::vector<double>> o = {{1, 2}, {3, 4}, {5, 6}, {7, 8}};
  const std::vector<double> a = {0.5, -0.5};
  for (std::size_t t = 0; t < o.size(); ++t) {
    rows.write(o[t], x.data());
    // o_t, a_{t-1}, a_{t-2}, u_{t-1}, then o_{t-1}, o_{t-2}
    EXPECT_EQ(x[0], o[t][0]);
    for (std::size_t j = 0; j < 2; ++j) {
      const std::size_t k = 8 + 2 * j;
      EXPECT_EQ(x[k], t > j ? o[t - 1 - j][0] : 0.0) << t << " " << j;
      EXPECT_EQ(x[k + 1], t > j ? o[t - 1 - j][1] : 0.0) << t << " " << j;
    }
    EXPECT_EQ(x[6], static_cast<float>(0.5 * static_cast<double>(t)));  // the integral after the older commands
    rows.push(a);
  }
  rows.clear();
  rows.write(o[0], x.data());
  for (std::size_t k = 8; k < 12; ++k) EXPECT_EQ(x[k], 0.0F) << k;
  // the older observations are scaled as observations
  Actor actor(c);
  for (int k = 8; k < 12; ++k) EXPECT_FLOAT_EQ(actor->lstm->input_scale[k].item<float>(), 2.0F) << k;
  EXPECT_FLOAT_EQ(actor->lstm->input_scale[7].item<float>(), 4.0F);
  auto bad = c;
  bad.observation_history = 0;
  EXPECT_THROW(Actor{bad}, Error);
}

// pseudo_open_loop = k: on a loop whose o_t = d_t - u_{t-k} / (pi/2), the older observations and the averages hold
// the disturbance d itself, whatever the commands, while o_t stays as measured.
TEST(InputRows, EachSegmentOfTheEpisodeHasItsOwnBlock) {
  auto c = small(2, 2);
  c.command_history = 2;
  c.command_integral = true;
  c.observation_history = 2;
  c.input_memory = {3};
  NetworkConfig plain = c;
  c.input_segments = {3, 5};
  const auto B = plain.input_size();
  EXPECT_EQ(c.block_input_size(), B);
  EXPECT_EQ(c.input_size(), 3 * B);
  EXPECT_NE(c.describe().find(" seg=3,5"), std::string::npos) << c.describe();
  EXPECT_EQ(NetworkConfig::parse(c.describe()).input_segments, (std::vector<std::int64_t>{3, 5}));
  // Two episodes: the rows of the segmented state are the plain rows, moved to the block of the frame's segment.
  InputRows rows(c), reference(plain);
  std::vector<float> x(static_cast<std::size_t>(c.input_size()), 7.0F), y(static_cast<std::size_t>(B));
  for (int episode = 0; episode < 2; ++episode) {
    rows.clear();
    reference.clear();
    for (int t = 0; t < 8; ++t) {
      const std::array<double, 2> o{std::sin(0.4 * t + episode), 0.1 * t}, a{0.01 * t, -0.02 * t};
      rows.write(o, x.data());
      reference.write(o, y.data());
      const int segment = t < 3 ? 0 : (t < 5 ? 1 : 2);
      for (int s = 0; s < 3; ++s) {
        for (std::int64_t i = 0; i < B; ++i) {
          const float want = s == segment ? y[static_cast<std::size_t>(i)] : 0.0F;
          ASSERT_EQ(x[static_cast<std::size_t>(s * B + i)], want) << episode << " " << t << " " << s << " " << i;
        }
      }
      rows.push(a);
      reference.push(a);
    }
  }
  auto bad = c;
  bad.input_segments = {5, 5};
  EXPECT_THROW(InputRows{bad}, Error);
}

TEST(InputRows, PseudoOpenLoopValuesAreTheDisturbanceWhateverTheCommands) {
  auto c = small(2, 2);
  c.command_history = 4;
  c.command_integral = true;
  c.observation_history = 3;
  c.input_memory = {4};
  c.pseudo_open_loop = 3;
  EXPECT_EQ(c.memory_block_size(), 2);  // the averages of p, not of u
  EXPECT_EQ(c.input_size(), 2 + 5 * 2 + 2 * 2 + 2);
  EXPECT_NE(c.describe().find(" pol=3"), std::string::npos) << c.describe();
  EXPECT_EQ(NetworkConfig::parse(c.describe()).pseudo_open_loop, 3);
  InputRows rows(c);
  std::vector<float> x(static_cast<std::size_t>(c.input_size()));
  std::vector<std::array<double, 2>> d, u;  // u[t] = a_0 + ... + a_t
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int t = 0; t < 40; ++t) {
    d.push_back({std::sin(0.3 * t), std::cos(0.2 * t) + 0.5});
    std::vector<double> o(2);
    for (int i = 0; i < 2; ++i) {
      const double position = t >= 3 ? u[static_cast<std::size_t>(t - 3)][static_cast<std::size_t>(i)] : 0.0;
      o[static_cast<std::size_t>(i)] = d.back()[static_cast<std::size_t>(i)] - position / units::kRadPerLambdaD;
    }
    rows.write(o, x.data());
    EXPECT_FLOAT_EQ(x[0], static_cast<float>(o[0]));
    for (std::size_t j = 0; j < 2; ++j) {  // p_{t-1}, p_{t-2} after the commands and their sum
      for (std::size_t i = 0; i < 2; ++i) {
        const double want = static_cast<std::size_t>(t) > j ? d[static_cast<std::size_t>(t) - 1 - j][i] : 0.0;
        EXPECT_NEAR(x[12 + 2 * j + i], want, 1e-5) << t << " " << j << " " << i;
      }
    }
    for (std::size_t i = 0; i < 2; ++i) {  // the average over 4 frames of d
      double weighted = 0.0, total = 0.0;
      for (int k = 0; k <= t; ++k) {
        const double w = std::pow(0.75, t - k);
        weighted += w * d[static_cast<std::size_t>(k)][i];
        total += w;
      }
      EXPECT_NEAR(x[16 + i], weighted / total, 1e-5) << t << " " << i;
    }
    const std::array<double, 2> a{noise(rng), noise(rng)};
    rows.push(a);
    u.push_back({(t > 0 ? u.back()[0] : 0.0) + a[0], (t > 0 ? u.back()[1] : 0.0) + a[1]});
  }
  // k - 1 past commands and the integral are what p is built from
  auto bad = c;
  bad.command_history = 1;
  EXPECT_THROW(Actor{bad}, Error);
  bad = c;
  bad.command_integral = false;
  bad.input_memory.clear();
  EXPECT_THROW(Actor{bad}, Error);
}

}  // namespace
}  // namespace aorl::rl
