// The real-time policy against the formulas of model.hpp written out in double precision, and its fault handling.

#include "aorl/rt/policy.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "aorl/rt/controller.hpp"
#include "../support/rt_print.hpp"

namespace aorl::rt {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// The model's equations, plainly, in double.
class Reference {
 public:
  explicit Reference(const Model& m)
      : m_(m), h_(m.lstm_size, 0.0), c_(m.lstm_size, 0.0), commands_(m.command_history * m.action_size, 0.0f) {}

  // x = (o_t, a_{t-1}, ..., a_{t-k}[, a_0 + ... + a_{t-1}][, the averages]): `prev` is a_{t-1}, the older commands
  // are the earlier calls' `prev`.
  std::vector<double> step(const std::vector<float>& obs, const std::vector<float>& prev) {
    const std::size_t I = m_.input_size(), H = m_.lstm_size, F = m_.hidden_size, A = m_.action_size;
    commands_.insert(commands_.begin(), prev.begin(), prev.end());
    commands_.resize(m_.command_history * A);
    sum_.resize(A, 0.0);
    for (std::size_t j = 0; j < A; ++j) sum_[j] += prev[j];
    // The input memory: for each time constant the weighted mean of z = (o, u) over the frames so far, frame j's
    // weight (1 - 1/tau)^(t - j), normalised (the closed form of model.hpp's recursion).
    const std::size_t O = m_.observation_size, Z = O + A;
    std::vector<double> z_now(obs.begin(), obs.end());
    z_now.insert(z_now.end(), sum_.begin(), sum_.end());
    history_.push_back(z_now);
    std::vector<double> averages;
    for (const std::uint32_t tau : m_.input_memory) {
      std::vector<double> weighted(Z, 0.0);
      double total = 0.0;
      for (std::size_t j = 0; j < history_.size(); ++j) {
        const double w = std::pow(1.0 - 1.0 / tau, static_cast<double>(history_.size() - 1 - j));
        for (std::size_t i = 0; i < Z; ++i) weighted[i] += w * history_[j][i];
        total += w;
      }
      for (const double v : weighted) averages.push_back(v / total);
    }
    const std::size_t recent = I - averages.size();
    std::vector<double> x(I);
    for (std::size_t k = 0; k < I; ++k) {
      const std::size_t c = k - O;  // the command inputs' index
      const double v = k < O                  ? obs[k]
                       : k >= recent          ? averages[k - recent]
                       : c < commands_.size() ? commands_[c]
                                              : sum_[c - commands_.size()];
      x[k] = (v - m_.input_offset[k]) * m_.input_scale[k];
    }
    std::vector<double> z(4 * H);
    for (std::size_t r = 0; r < 4 * H; ++r) {
      double s = m_.bias[r];
      for (std::size_t k = 0; k < I; ++k) s += double{m_.w_input[r * I + k]} * x[k];
      for (std::size_t k = 0; k < H; ++k) s += double{m_.w_recurrent[r * H + k]} * h_[k];
      z[r] = s;
    }
    auto gate = [this](double v) {
      switch (m_.gate) {
        case Gate::kHardSigmoidKeras: return std::clamp(0.2 * v + 0.5, 0.0, 1.0);
        case Gate::kHardSigmoidTorch: return std::clamp(v / 6.0 + 0.5, 0.0, 1.0);
        case Gate::kSigmoid: return 1.0 / (1.0 + std::exp(-v));
      }
      return 0.0;
    };
    for (std::size_t k = 0; k < H; ++k) {
      const double i = gate(z[k]), f = gate(z[H + k]), o = gate(z[2 * H + k]), g = std::tanh(z[3 * H + k]);
      c_[k] = f * c_[k] + i * g;
      h_[k] = o * std::tanh(c_[k]);
    }
    std::vector<double> y(F);
    for (std::size_t r = 0; r < F; ++r) {
      double s = m_.fc_bias[r];
      for (std::size_t k = 0; k < H; ++k) s += double{m_.fc_weight[r * H + k]} * h_[k];
      y[r] = std::max(0.0, s);
    }
    std::vector<double> a(A);
    for (std::size_t j = 0; j < A; ++j) {
      double s = m_.out_bias[j];
      for (std::size_t k = 0; k < F; ++k) s += double{m_.out_weight[j * F + k]} * y[k];
      a[j] = m_.output_scale[j] * std::tanh(s) + m_.output_offset[j];
    }
    return a;
  }

 private:
  const Model& m_;
  std::vector<double> h_, c_;
  std::vector<float> commands_;  // a_{t-1} .. a_{t-k}, newest first
  std::vector<double> sum_;      // a_0 + ... + a_{t-1}
  std::vector<std::vector<double>> history_;  // z = (o, a_0 + ... + a_{t-1}) of every frame so far
};

// A reproducible input sequence: observations that wander like a residual, previous commands fed back.
struct Inputs {
  std::mt19937_64 rng{11};
  std::normal_distribution<float> n{0.0f, 1.0f};
  std::vector<float> obs, prev;
  Inputs(std::size_t O, std::size_t A) : obs(O, 0.0f), prev(A, 0.0f) {}
  void next(std::size_t t) {
    for (std::size_t k = 0; k < obs.size(); ++k) {
      obs[k] = 0.8f * std::sin(0.07f * static_cast<float>(t) + static_cast<float>(k)) + 0.3f * n(rng);
    }
  }
};

// The largest |a_j| difference between the policy and Reference over `steps` frames of Inputs (2 observations, 2
// commands), each command fed back as the next previous command; infinity if a step does not return kOk.
double difference_to_reference(Policy& policy, const Model& m, std::size_t steps) {
  Reference ref(m);
  Inputs in(2, 2);
  std::vector<float> cmd(2);
  double max_diff = 0.0;
  for (std::size_t t = 0; t < steps; ++t) {
    in.next(t);
    if (policy.step(in.obs.data(), in.prev.data(), cmd.data()) != Status::kOk) {
      return std::numeric_limits<double>::infinity();
    }
    const auto a = ref.step(in.obs, in.prev);
    for (std::size_t j = 0; j < 2; ++j) max_diff = std::max(max_diff, std::abs(a[j] - double{cmd[j]}));
    in.prev = cmd;
  }
  return max_diff;
}

class PolicyMatchesReference : public ::testing::TestWithParam<std::tuple<Gate, int>> {};

TEST_P(PolicyMatchesReference, OverAThousandSteps) {
  const auto [gate, lstm] = GetParam();
  Model m = random_model(2, 2, static_cast<std::uint32_t>(lstm), 24, gate, 0.8f, 7);
  m.input_offset = {0.1f, -0.2f, 0.0f, 0.05f};
  m.input_scale = {2.0f, 0.5f, 1.5f, 1.0f};
  m.output_offset = {0.01f, -0.02f};
  Policy policy(m);
  EXPECT_LT(difference_to_reference(policy, m, 1000), 1e-5) << to_string(gate) << " lstm " << lstm;
  EXPECT_EQ(policy.counters().steps, 1000u);
  EXPECT_EQ(policy.counters().nonfinite_inputs + policy.counters().nonfinite_outputs, 0u);
}

INSTANTIATE_TEST_SUITE_P(Gates, PolicyMatchesReference,
                         ::testing::Combine(::testing::Values(Gate::kHardSigmoidKeras, Gate::kHardSigmoidTorch,
                                                              Gate::kSigmoid),
                                            ::testing::Values(1, 7, 64, 256)));

// A command history of k and the command integral: the policy is given a_{t-1} only and keeps a_{t-2} .. a_{t-k} and
// the sum of its own steps' commands; a reset clears them, and a fallback step leaves them as they were (the clean
// run without that frame continues alike).
TEST(RtPolicy, CommandHistoryIntegralAndMemoryFeedTheOlderCommands) {
  struct Case {
    std::uint32_t k;
    bool integral;
    std::vector<std::uint32_t> memory;
  };
  for (const auto& [k, integral, memory] : {Case{2u, false, {}}, Case{4u, false, {}}, Case{1u, true, {}},
                                            Case{3u, true, {}}, Case{1u, true, {1, 4, 60}}, Case{2u, true, {7}}}) {
    SCOPED_TRACE(::testing::Message() << "k " << k << (integral ? " with the integral" : "") << " and "
                                      << memory.size() << " averages");
    Model m = random_model(2, 2, 12, 10, Gate::kHardSigmoidKeras, 0.8f, 9, k, integral, memory);
    for (std::size_t i = 2; i < m.input_size(); ++i) m.input_scale[i] = 1.0f + 0.25f * static_cast<float>(i);
    Policy policy(m);
    // The averages of a float32 sum of up to 300 commands round differently from the reference's doubles.
    EXPECT_LT(difference_to_reference(policy, m, 300), memory.empty() ? 1e-5 : 1e-4) << "k " << k;

    // After reset, the same inputs give the same commands as a fresh policy.
    auto run = [](Policy& p, std::size_t bad) {
      Inputs inputs(2, 2);
      std::vector<float> out(2), all;
      for (std::size_t t = 0; t < 30; ++t) {
        inputs.next(t);
        std::vector<float> prev = inputs.prev;
        if (t == bad) prev[0] = kNaN;
        const Status s = p.step(inputs.obs.data(), prev.data(), out.data());
        if (s == Status::kOk) inputs.prev = out;
        if (t != bad) all.insert(all.end(), out.begin(), out.end());
      }
      return all;
    };
    policy.reset();
    Policy fresh(m);
    const auto clean = run(fresh, 1000);
    EXPECT_EQ(run(policy, 1000), clean) << "k " << k;
    // A NaN previous command at frame 12: skipped whole, memory and history alike. The following frames are those of
    // a run that never saw frame 12 with its inputs; compare with such a run by stepping a policy on the same
    // inputs minus that frame.
    Policy faulty(m), skipping(m);
    const auto with_fault = run(faulty, 12);
    Inputs inputs(2, 2);
    std::vector<float> out(2), skipped;
    for (std::size_t t = 0; t < 30; ++t) {
      inputs.next(t);
      if (t == 12) continue;
      ASSERT_EQ(skipping.step(inputs.obs.data(), inputs.prev.data(), out.data()), Status::kOk);
      inputs.prev = out;
      skipped.insert(skipped.end(), out.begin(), out.end());
    }
    EXPECT_EQ(with_fault, skipped) << "k " << k;
    EXPECT_NE(with_fault, clean) << "k " << k;
  }
}

TEST(RtPolicy, ResetRestartsTheSequence) {
  const Model m = random_model(2, 2, 16, 16, Gate::kHardSigmoidKeras, 1.0f, 2);
  Policy policy(m);
  auto run = [&policy] {
    Inputs in(2, 2);
    std::vector<float> cmd(2), all;
    for (std::size_t t = 0; t < 50; ++t) {
      in.next(t);
      policy.step(in.obs.data(), in.prev.data(), cmd.data());
      in.prev = cmd;
      all.insert(all.end(), cmd.begin(), cmd.end());
    }
    return all;
  };
  const auto first = run();
  policy.reset();
  EXPECT_EQ(run(), first);  // bit-identical
  policy.reset();
  EXPECT_EQ(policy.h().norm(), 0.0f);
  EXPECT_EQ(policy.c().norm(), 0.0f);
  EXPECT_EQ(policy.counters().steps, 100u);  // reset() keeps the counters
  policy.reset_counters();
  EXPECT_EQ(policy.counters().steps, 0u);
}

TEST(RtPolicy, CommandsAreClampedToTheConfiguredLimit) {
  Model m = random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 3);
  for (float& w : m.out_bias) w = 5.0f;  // saturate tanh at +1
  Options o;
  o.command_limit = 0.25f;
  Policy policy(m, o);
  EXPECT_EQ(policy.command_limit(0), 0.25f);
  const float obs[2] = {0.1f, 0.2f}, prev[2] = {0.0f, 0.0f};
  float cmd[2];
  EXPECT_EQ(policy.step(obs, prev, cmd), Status::kOk);
  EXPECT_EQ(cmd[0], 0.25f);
  EXPECT_EQ(cmd[1], 0.25f);
  EXPECT_EQ(policy.counters().clamped, 1u);
  // Without a configured limit the model's bound applies: tanh * 1 never exceeds it.
  Policy own(m);
  EXPECT_EQ(own.command_limit(1), 1.0f);
  own.step(obs, prev, cmd);
  EXPECT_LE(cmd[0], 1.0f);
  EXPECT_GT(cmd[0], 0.99f);
}

// Runs `steps` steps of the sequence with a NaN injected at `bad` (or none), returning every command.
std::vector<float> run_with_fault(Policy& policy, std::size_t steps, std::size_t bad, bool in_previous = false) {
  Inputs in(2, 2);
  std::vector<float> cmd(2), all;
  for (std::size_t t = 0; t < steps; ++t) {
    in.next(t);
    std::vector<float> obs = in.obs, prev = in.prev;
    if (t == bad) (in_previous ? prev[1] : obs[0]) = kNaN;
    policy.step(obs.data(), prev.data(), cmd.data());
    if (t != bad) in.prev = cmd;
    all.insert(all.end(), cmd.begin(), cmd.end());
  }
  return all;
}

TEST(RtPolicy, NonFiniteInputHoldsTheLastCommandAndKeepsTheState) {
  const Model m = random_model(2, 2, 16, 16, Gate::kHardSigmoidKeras, 1.0f, 4);
  Policy clean(m), faulty(m);
  const auto ref = run_with_fault(clean, 40, 1000);
  const auto got = run_with_fault(faulty, 40, 20);
  // Frame 20 repeats frame 19's command; the memory skipped frame 20, so later frames see one frame less of
  // history than the clean run but stay finite.
  EXPECT_EQ(got[40], got[38]);
  EXPECT_EQ(got[41], got[39]);
  for (std::size_t k = 0; k < 40; ++k) EXPECT_EQ(got[k], ref[k]) << k;
  for (const float v : got) EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ(faulty.counters().nonfinite_inputs, 1u);
  EXPECT_EQ(faulty.counters().consecutive_fallbacks, 0u);  // later good steps cleared it
  EXPECT_EQ(faulty.counters().steps, 40u);
}

TEST(RtPolicy, FallbackLeavesTheLstmStateUntouched) {
  const Model m = random_model(2, 2, 16, 16, Gate::kSigmoid, 1.0f, 4);
  Policy policy(m);
  const float obs[2] = {0.3f, -0.1f}, prev[2] = {0.05f, 0.0f};
  float cmd[2];
  policy.step(obs, prev, cmd);
  const Eigen::VectorXf h = policy.h(), c = policy.c();
  for (const float bad : {kNaN, kInf, -kInf}) {
    const float obs_bad[2] = {bad, 0.0f}, prev_bad[2] = {0.0f, bad};
    EXPECT_EQ(policy.step(obs_bad, prev, cmd), Status::kNonFiniteInput);
    EXPECT_EQ(policy.step(obs, prev_bad, cmd), Status::kNonFiniteInput);
  }
  EXPECT_EQ(Eigen::VectorXf(policy.h()), h);
  EXPECT_EQ(policy.c(), c);
  EXPECT_EQ(policy.counters().nonfinite_inputs, 6u);
  EXPECT_EQ(policy.counters().consecutive_fallbacks, 6u);
}

TEST(RtPolicy, IntegratorAndZeroFallbacks) {
  const Model m = random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 5);
  Options o;
  o.fallback = Fallback::kIntegrator;
  o.integrator_gain = 0.4f;
  o.command_per_observation = 1.5707963f;
  Policy integ(m, o);
  const float prev[2] = {0.0f, kNaN};
  const float obs[2] = {0.5f, -0.25f};
  float cmd[2];
  EXPECT_EQ(integ.step(obs, prev, cmd), Status::kNonFiniteInput);
  EXPECT_FLOAT_EQ(cmd[0], 0.4f * 1.5707963f * 0.5f);
  EXPECT_FLOAT_EQ(cmd[1], 0.4f * 1.5707963f * -0.25f);
  const float obs_nan[2] = {kNaN, 1.0f};
  const float prev_ok[2] = {0.0f, 0.0f};
  EXPECT_EQ(integ.step(obs_nan, prev_ok, cmd), Status::kNonFiniteInput);
  EXPECT_EQ(cmd[0], 0.0f);                          // the bad component contributes nothing
  EXPECT_FLOAT_EQ(cmd[1], 0.4f * 1.5707963f * 1.0f);  // the good one still corrects

  o.fallback = Fallback::kZero;
  Policy zero(m, o);
  zero.step(obs, prev_ok, cmd);
  EXPECT_EQ(zero.step(obs_nan, prev_ok, cmd), Status::kNonFiniteInput);
  EXPECT_EQ(cmd[0], 0.0f);
  EXPECT_EQ(cmd[1], 0.0f);

  // A fallback command is clamped like any other.
  o.fallback = Fallback::kIntegrator;
  o.integrator_gain = 100.0f;
  o.command_limit = 0.5f;
  Policy big(m, o);
  EXPECT_EQ(big.step(obs_nan, prev_ok, cmd), Status::kNonFiniteInput);
  EXPECT_EQ(cmd[1], 0.5f);
  EXPECT_EQ(big.counters().clamped, 1u);
}

TEST(RtPolicy, SupervisorReturnsTheIntegratorOutOfRangeWhileTheMemoryFollows) {
  const Model m = random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 5);
  Options o;
  o.integrator_gain = 0.4f;
  o.supervise_limit = 0.5f;
  o.supervise_frames = 2;
  Policy supervised(m, o);
  Policy plain(m);
  const float prev[2] = {0.01f, -0.02f};
  // |o| in, out (takeover), in, in (hand back on the second calm step), in.
  const std::vector<std::array<float, 2>> frames{{0.1f, 0.2f}, {0.1f, -0.8f}, {0.3f, 0.0f}, {0.2f, 0.1f}, {0.0f, 0.4f}};
  const std::vector<Status> expected{Status::kOk, Status::kSupervised, Status::kSupervised, Status::kOk, Status::kOk};
  for (std::size_t t = 0; t < frames.size(); ++t) {
    float a[2], b[2];
    EXPECT_EQ(supervised.step(frames[t].data(), prev, a), expected[t]) << "step " << t;
    plain.step(frames[t].data(), prev, b);
    if (expected[t] == Status::kSupervised) {
      for (int j = 0; j < 2; ++j) EXPECT_FLOAT_EQ(a[j], 0.4f * o.command_per_observation * frames[t][j]);
    } else {
      for (int j = 0; j < 2; ++j) EXPECT_EQ(a[j], b[j]);
    }
    // The network ran on every step: the same memory as without a supervisor.
    EXPECT_EQ(Eigen::VectorXf(supervised.h()), Eigen::VectorXf(plain.h()));
  }
  EXPECT_EQ(supervised.counters().supervised, 2u);
  EXPECT_EQ(supervised.counters().takeovers, 1u);
  EXPECT_EQ(supervised.counters().consecutive_fallbacks, 0u);  // not a fault
  o.supervise_limit = -1.0f;
  EXPECT_THROW(Policy(m, o), Error);
}

TEST(RtPolicy, NonFiniteOutputFallsBackAndKeepsTheState) {
  // Finite but enormous weights and inputs: the products overflow to inf - inf = NaN.
  Model m = random_model(2, 2, 4, 4, Gate::kHardSigmoidKeras, 1.0f, 6);
  m.w_input[0] = 3e38f;
  m.w_input[1] = -3e38f;
  Policy policy(m);
  const float ok[2] = {0.1f, 0.1f}, zero[2] = {0.0f, 0.0f};
  float cmd[2], held[2];
  ASSERT_EQ(policy.step(ok, zero, held), Status::kOk);
  const Eigen::VectorXf c = policy.c();
  const float huge[2] = {1e10f, 1e10f};
  EXPECT_EQ(policy.step(huge, zero, cmd), Status::kNonFiniteOutput);
  EXPECT_EQ(cmd[0], held[0]);  // hold_last
  EXPECT_EQ(cmd[1], held[1]);
  EXPECT_EQ(policy.c(), c);
  EXPECT_EQ(policy.counters().nonfinite_outputs, 1u);
}

TEST(RtPolicy, DecayingMemoryNeverBecomesSubnormal) {
  // A cell that is written once (observation 1 opens the input gate) and then forgets half of itself per frame.
  const std::uint32_t H = 4;
  Model m = random_model(2, 2, H, 3, Gate::kHardSigmoidKeras, 1.0f, 1);
  std::fill(m.w_input.begin(), m.w_input.end(), 0.0f);
  std::fill(m.w_recurrent.begin(), m.w_recurrent.end(), 0.0f);
  for (std::uint32_t k = 0; k < H; ++k) {
    m.w_input[k * m.input_size()] = 20.0f;  // i = clip(0.2 (20 o - 10) + 0.5) = 1 at o = 1, 0 at o = 0
    m.bias[k] = -10.0f;
    m.bias[H + k] = 0.0f;        // f = 0.5
    m.bias[2 * H + k] = 10.0f;   // o = 1
    m.bias[3 * H + k] = 1.0f;    // g = tanh(1)
  }
  Policy policy(m);
  const float one[2] = {1.0f, 0.0f}, zero[2] = {0.0f, 0.0f};
  float cmd[2];
  policy.step(one, zero, cmd);
  EXPECT_NEAR(policy.c()[0], std::tanh(1.0), 1e-6);
  bool reached_zero = false;
  for (int t = 0; t < 300; ++t) {
    ASSERT_EQ(policy.step(zero, zero, cmd), Status::kOk);
    for (std::uint32_t k = 0; k < H; ++k) {
      ASSERT_NE(std::fpclassify(policy.c()[k]), FP_SUBNORMAL) << t;
      ASSERT_NE(std::fpclassify(policy.h()[k]), FP_SUBNORMAL) << t;
    }
    reached_zero = reached_zero || policy.c()[0] == 0.0f;
  }
  EXPECT_TRUE(reached_zero);
}

TEST(RtPolicy, StepIsNoexceptAndOptionsAreChecked) {
  static_assert(noexcept(std::declval<Policy&>().step(nullptr, nullptr, nullptr)));
  static_assert(noexcept(std::declval<Policy&>().reset()));
  const Model m = random_model(1, 2, 4, 4, Gate::kHardSigmoidKeras, 1.0f, 6);
  Options o;
  o.fallback = Fallback::kIntegrator;
  EXPECT_THROW(Policy(m, o), Error);  // 1 observation cannot drive 2 commands
  o = {};
  o.command_limit = -1.0f;
  EXPECT_THROW(Policy(m, o), Error);
  Model bad = m;
  bad.bias.clear();
  EXPECT_THROW(Policy{bad}, Error);
  EXPECT_EQ(parse_fallback("zero"), Fallback::kZero);
  EXPECT_THROW(parse_fallback("freeze"), Error);
}

TEST(RtPolicy, ControllerAdapterMatchesThePolicy) {
  const Model m = random_model(2, 2, 16, 8, Gate::kHardSigmoidKeras, 1.0f, 8);
  PolicyController controller(m);
  Policy policy(m);
  Eigen::VectorXd obs(2), prev = Eigen::VectorXd::Zero(2), action(2);
  float o[2], p[2] = {0.0f, 0.0f}, cmd[2];
  for (int t = 0; t < 100; ++t) {
    obs << std::sin(0.1 * t), std::cos(0.13 * t);
    controller.act(obs, prev, action);
    o[0] = static_cast<float>(obs[0]);
    o[1] = static_cast<float>(obs[1]);
    policy.step(o, p, cmd);
    EXPECT_EQ(action[0], double{cmd[0]});
    EXPECT_EQ(action[1], double{cmd[1]});
    prev = action;
    p[0] = cmd[0];
    p[1] = cmd[1];
  }
  EXPECT_EQ(controller.name(), "rdpg-rt");
}

}  // namespace
}  // namespace aorl::rt
