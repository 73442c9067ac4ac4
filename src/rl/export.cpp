#include "aorl/rl/export.hpp"

#include <cstring>
#include <sstream>

#include <fmt/ranges.h>

#include "aorl/core/error.hpp"
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/policy.hpp"

namespace aorl::rl {

rt::Gate to_runtime_gate(GateActivation activation) {
  switch (activation) {
    case GateActivation::kHardSigmoidKeras: return rt::Gate::kHardSigmoidKeras;
    case GateActivation::kHardSigmoidTorch: return rt::Gate::kHardSigmoidTorch;
    case GateActivation::kSigmoid: return rt::Gate::kSigmoid;
  }
  fail("unknown gate activation {}", static_cast<int>(activation));
}

namespace {

// The values of `t` in row-major order, as float32 on the CPU, checked against the expected shape.
std::vector<float> values(const torch::Tensor& t, std::initializer_list<std::int64_t> shape, const char* name) {
  if (t.sizes() != c10::IntArrayRef(shape)) {
    std::ostringstream got, want;
    got << t.sizes();
    want << c10::IntArrayRef(shape);
    fail("export: the actor's {} has shape {}, expected {}", name, got.str(), want.str());
  }
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  std::vector<float> out(static_cast<std::size_t>(c.numel()));
  std::memcpy(out.data(), c.data_ptr<float>(), out.size() * sizeof(float));
  return out;
}

}  // namespace

rt::Model to_runtime_model(const Actor& actor, const std::string& provenance) {
  torch::NoGradGuard no_grad;
  const NetworkConfig& n = actor->config();
  if (n.pseudo_open_loop > 0) {
    fail("the runtime format has no pseudo-open-loop inputs (rdpg.pseudo_open_loop = {}): run this policy through "
         "LibTorch",
         n.pseudo_open_loop);
  }
  if (!n.input_segments.empty()) {
    fail("the runtime format has no episode segments (rdpg.input_segments = [{}]): run this policy through LibTorch",
         fmt::join(n.input_segments, ", "));
  }
  const std::int64_t I = n.input_size(), H = n.lstm_size, F = n.hidden_size, A = n.action_size;
  rt::Model m;
  m.observation_size = static_cast<std::uint32_t>(n.observation_size);
  m.action_size = static_cast<std::uint32_t>(n.action_size);
  m.lstm_size = static_cast<std::uint32_t>(n.lstm_size);
  m.hidden_size = static_cast<std::uint32_t>(n.hidden_size);
  m.command_history = static_cast<std::uint32_t>(n.command_history);
  m.command_integral = n.command_integral;
  m.observation_history = static_cast<std::uint32_t>(n.observation_history);
  m.input_memory.assign(n.input_memory.begin(), n.input_memory.end());
  m.gate = to_runtime_gate(n.gate_activation);
  m.description = n.describe();
  if (!provenance.empty()) m.description += "\n" + provenance;
  // ActorImpl::step feeds (o_t, a_{t-1}, ..., a_{t-k}[, the integral][, o_{t-1}, ...][, the averages]) to the LSTM
  // without an offset.
  m.input_offset.assign(static_cast<std::size_t>(I), 0.0f);
  // The actor's LSTM multiplies its inputs by lstm->input_scale (NetworkConfig::observation_scale, action_scale) when
  // they are scaled.
  if (actor->lstm->input_scale.defined()) {
    m.input_scale = values(actor->lstm->input_scale, {I}, "lstm.input_scale");
  } else {
    m.input_scale.assign(static_cast<std::size_t>(I), 1.0f);
  }
  // LstmCellImpl orders its rows [i; f; o; g], the runtime's order: no permutation.
  m.w_input = values(actor->lstm->w_input, {4 * H, I}, "lstm.w_input");
  m.w_recurrent = values(actor->lstm->w_recurrent, {4 * H, H}, "lstm.w_recurrent");
  m.bias = values(actor->lstm->bias, {4 * H}, "lstm.bias");
  m.fc_weight = values(actor->fc->weight, {F, H}, "fc.weight");
  m.fc_bias = values(actor->fc->bias, {F}, "fc.bias");
  m.out_weight = values(actor->out->weight, {A, F}, "out.weight");
  m.out_bias = values(actor->out->bias, {A}, "out.bias");
  m.output_scale.assign(static_cast<std::size_t>(A), static_cast<float>(n.action_limit));
  m.output_offset.assign(static_cast<std::size_t>(A), 0.0f);
  // ActorImpl::head adds skip(x * lstm->input_scale), the runtime's skip_weight x' with a zero offset.
  if (actor->skip) m.skip_weight = values(actor->skip->weight, {A, I}, "skip.weight");
  try {
    m.validate();
  } catch (const rt::Error& e) {
    fail("export: {}", e.what());
  }
  return m;
}

rt::Model runtime_model_of_policy(const std::filesystem::path& policy) {
  RlPolicy loaded = RlPolicy::load(policy);
  if (loaded.base() != nullptr) {
    fail("{}: a residual policy (the actor corrects a {} controller): the real-time runtime runs an actor alone, "
         "so it is not exported; run it with --runtime torch",
         policy_file(policy).string(), loaded.base()->name());
  }
  return to_runtime_model(loaded.actor(), "exported from " + std::filesystem::absolute(policy_file(policy)).string());
}

std::filesystem::path export_policy(const std::filesystem::path& policy, const std::filesystem::path& out) {
  const rt::Model model = runtime_model_of_policy(policy);
  const std::filesystem::path file = out.empty() ? policy_file(policy).parent_path() / kRuntimePolicyFile : out;
  try {
    rt::save(model, file);
  } catch (const rt::Error& e) {
    fail("export: {}", e.what());
  }
  return file;
}

}  // namespace aorl::rl
