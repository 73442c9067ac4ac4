#include "aorl/rl/networks.hpp"

#include <algorithm>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "aorl/core/error.hpp"
#include "aorl/core/names.hpp"
#include "aorl/core/units.hpp"

namespace aorl::rl {

std::string to_string(GateActivation activation) {
  switch (activation) {
    case GateActivation::kHardSigmoidKeras: return "hard_sigmoid_keras";
    case GateActivation::kHardSigmoidTorch: return "hard_sigmoid_torch";
    case GateActivation::kSigmoid: return "sigmoid";
  }
  return "unknown";
}

GateActivation parse_gate_activation(std::string_view name) {
  return parse_name("gate activation", name,
                    {GateActivation::kHardSigmoidKeras, GateActivation::kHardSigmoidTorch, GateActivation::kSigmoid});
}

torch::Tensor gate(const torch::Tensor& x, GateActivation activation) {
  switch (activation) {
    // clip(0.2 x + 0.5, 0, 1) = clip(1.2 x / 6 + 0.5, 0, 1): two operations instead of three.
    case GateActivation::kHardSigmoidKeras: return torch::hardsigmoid(x * 1.2);
    case GateActivation::kHardSigmoidTorch: return torch::hardsigmoid(x);
    case GateActivation::kSigmoid: return torch::sigmoid(x);
  }
  return x;
}

std::string NetworkConfig::describe() const {
  std::string s = fmt::format("obs={} act={} lstm={} fc={} gate={} limit={}", observation_size, action_size,
                              lstm_size, hidden_size, to_string(gate_activation), action_limit);
  if (scales_inputs()) s += fmt::format(" obs_scale={} act_scale={}", observation_scale, action_scale);
  if (command_history != 1) s += fmt::format(" hist={}", command_history);
  if (command_integral) s += " integral=1";
  if (observation_history != 1) s += fmt::format(" obs_hist={}", observation_history);
  if (!input_memory.empty()) s += fmt::format(" memory={}", fmt::join(input_memory, ","));
  if (pseudo_open_loop != 0) s += fmt::format(" pol={}", pseudo_open_loop);
  if (!input_segments.empty()) s += fmt::format(" seg={}", fmt::join(input_segments, ","));
  if (actor_skip) s += " skip=1";
  return s;
}

namespace {

// "10,100,1000" as numbers (std::stoll throws on anything else).
std::vector<std::int64_t> integer_list(const std::string& value) {
  std::vector<std::int64_t> list;
  for (std::size_t from = 0; from <= value.size();) {
    const auto comma = std::min(value.find(',', from), value.size());
    list.push_back(std::stoll(value.substr(from, comma - from)));
    from = comma + 1;
  }
  return list;
}

}  // namespace

NetworkConfig NetworkConfig::parse(std::string_view description) {
  NetworkConfig c;
  int seen = 0;
  std::string text(description);
  std::size_t pos = 0;
  try {
    while (pos < text.size()) {
      const auto end = std::min(text.find(' ', pos), text.size());
      const auto token = text.substr(pos, end - pos);
      pos = end + 1;
      const auto eq = token.find('=');
      if (eq == std::string::npos) fail("");
      const auto key = token.substr(0, eq);
      const auto value = token.substr(eq + 1);
      if (key == "obs") c.observation_size = std::stoll(value);
      else if (key == "act") c.action_size = std::stoll(value);
      else if (key == "lstm") c.lstm_size = std::stoll(value);
      else if (key == "fc") c.hidden_size = std::stoll(value);
      else if (key == "gate") c.gate_activation = parse_gate_activation(value);
      else if (key == "limit") c.action_limit = std::stod(value);
      else if (key == "obs_scale") c.observation_scale = std::stod(value);
      else if (key == "act_scale") c.action_scale = std::stod(value);
      else if (key == "hist") c.command_history = std::stoll(value);
      else if (key == "integral") c.command_integral = value == "1";
      else if (key == "obs_hist") c.observation_history = std::stoll(value);
      else if (key == "memory") c.input_memory = integer_list(value);
      else if (key == "pol") c.pseudo_open_loop = std::stoll(value);
      else if (key == "seg") c.input_segments = integer_list(value);
      else if (key == "skip") c.actor_skip = value == "1";
      else fail("");
      ++seen;
    }
  } catch (const std::exception&) {
    seen = -1;
  }
  // describe() puts each key once, in its order, the optional ones only when they differ from the defaults.
  if (seen < 6 || seen > 15 || c.describe() != text) fail("malformed network architecture '{}'", text);
  return c;
}

// ---------------------------------------------------------------------------------------------------------------
// Input rows: the features module's, with the learners' error type

InputMemory::InputMemory(const NetworkConfig& config) try : rt::InputMemory(config) {
} catch (const rt::Error& e) {
  fail("{}", e.what());
}

InputRows::InputRows(const NetworkConfig& config) try : rt::InputRows(config) {
} catch (const rt::Error& e) {
  fail("{}", e.what());
}

// ---------------------------------------------------------------------------------------------------------------
// LSTM cell

LstmCellImpl::LstmCellImpl(std::int64_t input_size, std::int64_t hidden_size, GateActivation activation,
                           const std::vector<double>& scale)
    : hidden_size_(hidden_size), activation_(activation) {
  torch::NoGradGuard no_grad;
  if (!scale.empty()) {
    if (static_cast<std::int64_t>(scale.size()) != input_size) {
      fail("LSTM input scale has {} values for {} inputs", scale.size(), input_size);
    }
    input_scale = register_buffer("input_scale", torch::tensor(scale, torch::kFloat32));
  }
  w_input = register_parameter("w_input", torch::empty({4 * hidden_size, input_size}));
  w_recurrent = register_parameter("w_recurrent", torch::empty({4 * hidden_size, hidden_size}));
  bias = register_parameter("bias", torch::zeros({4 * hidden_size}));
  torch::nn::init::xavier_uniform_(w_input);
  torch::nn::init::orthogonal_(w_recurrent);
  bias.narrow(0, hidden_size, hidden_size).fill_(1.0);  // Keras unit_forget_bias
}

LstmState LstmCellImpl::zero_state(std::int64_t batch) const {
  auto options = w_input.options();
  return {torch::zeros({batch, hidden_size_}, options), torch::zeros({batch, hidden_size_}, options)};
}

namespace {

// One cell update from the already projected input xw = x W^T + b ([B, 4H]). The rows of W, U and b are ordered
// [i; f; o; g] so that the three gates take one activation call.
LstmState cell(const torch::Tensor& xw, const LstmState& state, const torch::Tensor& w_recurrent,
               GateActivation activation) {
  const auto H = state.h.size(1);
  auto z = torch::addmm(xw, state.h, w_recurrent.t()).unsafe_split_with_sizes({3 * H, H}, 1);
  auto ifo = gate(z[0], activation).unsafe_chunk(3, 1);
  auto g = torch::tanh(z[1]);
  auto c = torch::addcmul(ifo[1] * state.c, ifo[0], g);
  auto h = ifo[2] * torch::tanh(c);
  return {h, c};
}

}  // namespace

LstmState LstmCellImpl::step(const torch::Tensor& x, const LstmState& state) const {
  const auto input = input_scale.defined() ? x * input_scale : x;
  return cell(torch::addmm(bias, input, w_input.t()), state, w_recurrent, activation_);
}

torch::Tensor LstmCellImpl::forward(const torch::Tensor& x, LstmState& state, const torch::Tensor& keep) const {
  // The input projection of all steps in one matrix product; per-step slices by unbind (indexing x[t] or narrow
  // made a training step about 4x slower).
  const auto T = x.size(0);
  auto xw = torch::matmul(input_scale.defined() ? x * input_scale : x, w_input.t()) + bias;
  auto steps = xw.unbind(0);
  std::vector<torch::Tensor> keeps;
  if (keep.defined()) keeps = keep.unbind(0);
  std::vector<torch::Tensor> outputs;
  outputs.reserve(static_cast<std::size_t>(T));
  for (std::int64_t t = 0; t < T; ++t) {
    auto next = cell(steps[static_cast<std::size_t>(t)], state, w_recurrent, activation_);
    if (keep.defined()) {
      // Zero the state after a padded step, so that the first real step starts from zero.
      const auto& k = keeps[static_cast<std::size_t>(t)];
      next.h = next.h * k;
      next.c = next.c * k;
    }
    state = next;
    outputs.push_back(state.h);
  }
  return torch::stack(outputs, 0);
}

// ---------------------------------------------------------------------------------------------------------------
// Actor and critic

namespace {

// Keras Dense default: Glorot-uniform weight, zero bias.
void keras_init(torch::nn::Linear& layer) {
  torch::NoGradGuard no_grad;
  torch::nn::init::xavier_uniform_(layer->weight);
  layer->bias.zero_();
}

void output_init(torch::nn::Linear& layer, double bound) {
  torch::NoGradGuard no_grad;
  if (bound > 0.0) {
    layer->weight.uniform_(-bound, bound);
    layer->bias.uniform_(-bound, bound);
  } else {
    keras_init(layer);
  }
}

void check(const NetworkConfig& c) {
  if (c.observation_size < 1 || c.action_size < 1 || c.lstm_size < 1 || c.hidden_size < 1 || c.command_history < 1 ||
      c.observation_history < 1) {
    fail("invalid network sizes ({})", c.describe());
  }
  if (c.pseudo_open_loop < 0) fail("network pseudo-open-loop lag must be >= 0, got {}", c.pseudo_open_loop);
  static_cast<void>(InputRows(c));  // throws on an invalid input memory or pseudo-open-loop lag
  if (!(c.action_limit > 0.0)) fail("network action_limit must be > 0, got {}", c.action_limit);
  if (!(c.observation_scale > 0.0) || !(c.action_scale > 0.0)) {
    fail("network input scales must be > 0, got observation_scale {} and action_scale {}", c.observation_scale,
         c.action_scale);
  }
}

// The LSTM's input multipliers (1 / scale per input), or none when the inputs are not scaled.
std::vector<double> lstm_input_scale(const NetworkConfig& c) {
  if (!c.scales_inputs()) return {};
  std::vector<double> s(static_cast<std::size_t>(c.observation_size), 1.0 / c.observation_scale);
  const auto older = static_cast<std::size_t>((c.observation_history - 1) * c.observation_size);
  s.resize(static_cast<std::size_t>(c.recent_input_size()) - older, 1.0 / c.action_scale);  // the commands, their sum
  s.resize(s.size() + older, 1.0 / c.observation_scale);  // the older observations
  for (std::size_t k = 0; k < c.input_memory.size(); ++k) {  // the averages of o (or p) and u
    s.resize(s.size() + static_cast<std::size_t>(c.observation_size), 1.0 / c.observation_scale);
    s.resize(s.size() + static_cast<std::size_t>(c.memory_block_size() - c.observation_size), 1.0 / c.action_scale);
  }
  const std::vector<double> block = s;  // each segment's block is scaled as the first
  for (std::size_t i = 0; i < c.input_segments.size(); ++i) s.insert(s.end(), block.begin(), block.end());
  return s;
}

}  // namespace

ActorImpl::ActorImpl(const NetworkConfig& config) : config_(config) {
  check(config);
  lstm = register_module("lstm", LstmCell(config.input_size(), config.lstm_size, config.gate_activation,
                                          lstm_input_scale(config)));
  fc = register_module("fc", torch::nn::Linear(config.lstm_size, config.hidden_size));
  out = register_module("out", torch::nn::Linear(config.hidden_size, config.action_size));
  keras_init(fc);
  output_init(out, config.output_init);
  if (config.actor_skip) {
    skip = register_module("skip", torch::nn::Linear(
                                       torch::nn::LinearOptions(config.input_size(), config.action_size).bias(false)));
    torch::NoGradGuard no_grad;
    skip->weight.zero_();
  }
}

torch::Tensor ActorImpl::nonlinear(const torch::Tensor& lstm_output) { return out(torch::relu(fc(lstm_output))); }

torch::Tensor ActorImpl::skip_inputs(const torch::Tensor& inputs) const {
  return lstm->input_scale.defined() ? inputs * lstm->input_scale : inputs;
}

torch::Tensor ActorImpl::head(const torch::Tensor& lstm_output, const torch::Tensor& inputs) {
  auto z = nonlinear(lstm_output);
  if (skip) z = z + skip(skip_inputs(inputs));
  return config_.action_limit * torch::tanh(z);
}

torch::Tensor ActorImpl::forward(const torch::Tensor& inputs, LstmState& state) {
  return head(lstm->forward(inputs, state), inputs);
}

torch::Tensor ActorImpl::step(const torch::Tensor& input, LstmState& state) {
  state = lstm->step(input, state);
  return head(state.h, input);
}

CriticImpl::CriticImpl(const NetworkConfig& config) : config_(config) {
  check(config);
  lstm = register_module("lstm", LstmCell(config.input_size(), config.lstm_size, config.gate_activation,
                                          lstm_input_scale(config)));
  fc = register_module("fc", torch::nn::Linear(config.lstm_size + config.action_size, config.hidden_size));
  out = register_module("out", torch::nn::Linear(config.hidden_size, 1));
  keras_init(fc);
  output_init(out, config.output_init);
}

torch::Tensor CriticImpl::features(const torch::Tensor& inputs, LstmState& state) {
  return lstm->forward(inputs, state);
}

torch::Tensor CriticImpl::head(const torch::Tensor& features, const torch::Tensor& actions) {
  const auto a = config_.action_scale != 1.0 ? actions * (1.0 / config_.action_scale) : actions;
  return out(torch::relu(fc(torch::cat({features, a}, -1))));
}

torch::Tensor CriticImpl::forward(const torch::Tensor& inputs, const torch::Tensor& actions, LstmState& state) {
  return head(features(inputs, state), actions);
}

// ---------------------------------------------------------------------------------------------------------------
// Target networks

void hard_update(torch::nn::Module& target, const torch::nn::Module& source) {
  torch::NoGradGuard no_grad;
  auto t = target.parameters();
  auto s = source.parameters();
  if (t.size() != s.size()) fail("hard_update: modules differ ({} vs {} parameters)", t.size(), s.size());
  for (std::size_t i = 0; i < t.size(); ++i) t[i].copy_(s[i]);
  auto tb = target.buffers();
  auto sb = source.buffers();
  for (std::size_t i = 0; i < tb.size() && i < sb.size(); ++i) tb[i].copy_(sb[i]);
}

void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau) {
  torch::NoGradGuard no_grad;
  auto t = target.parameters();
  auto s = source.parameters();
  for (std::size_t i = 0; i < t.size(); ++i) t[i].lerp_(s[i], tau);
}

}  // namespace aorl::rl
