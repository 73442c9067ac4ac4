#include "aorl/rt/features.hpp"

#include <numbers>
#include <string>

namespace aorl::rt {

namespace {

std::string join(const std::vector<std::int64_t>& values) {
  std::string s;
  for (std::size_t i = 0; i < values.size(); ++i) s += (i > 0 ? ", " : "") + std::to_string(values[i]);
  return s;
}

}  // namespace

FeatureConfig features_of(const Model& model) {
  FeatureConfig f;
  f.observation_size = model.observation_size;
  f.action_size = model.action_size;
  f.command_history = model.command_history;
  f.observation_history = model.observation_history;
  f.command_integral = model.command_integral;
  f.input_memory.assign(model.input_memory.begin(), model.input_memory.end());
  f.pseudo_open_loop = model.pseudo_open_loop;
  f.input_segments.assign(model.input_segments.begin(), model.input_segments.end());
  return f;
}

void FeatureConfig::validate() const {
  if (observation_size < 1 || action_size < 1) {
    throw Error("features: observation_size = " + std::to_string(observation_size) +
                " and action_size = " + std::to_string(action_size) + " must be >= 1");
  }
  if (command_history < 0) throw Error("features: command_history = " + std::to_string(command_history) + " < 0");
  if (observation_history < 1) {
    throw Error("features: observation_history = " + std::to_string(observation_history) + " must be >= 1");
  }
  if (!input_memory.empty() && !command_integral) {
    throw Error("features: input_memory needs command_integral");
  }
  for (const auto tau : input_memory) {
    if (tau < 1)
      throw Error("features: input_memory time constants must be >= 1 frame, got [" + join(input_memory) + "]");
  }
  for (std::size_t i = 0; i < input_segments.size(); ++i) {
    if (input_segments[i] < 1 || (i > 0 && input_segments[i] <= input_segments[i - 1])) {
      throw Error("features: input_segments must be ascending frames >= 1, got [" + join(input_segments) + "]");
    }
  }
  if (pseudo_open_loop < 0) throw Error("features: pseudo_open_loop = " + std::to_string(pseudo_open_loop) + " < 0");
  if (pseudo_open_loop > 0 &&
      (!command_integral || command_history < pseudo_open_loop - 1 || observation_size != action_size)) {
    throw Error("features: pseudo_open_loop = " + std::to_string(pseudo_open_loop) +
                " needs command_integral, command_history >= " + std::to_string(pseudo_open_loop - 1) + " (it is " +
                std::to_string(command_history) + ") and as many observations as actions (" +
                std::to_string(observation_size) + ", " + std::to_string(action_size) + ")");
  }
}

InputMemory::InputMemory(const FeatureConfig& config)
    : observation_size_(config.observation_size),
      block_size_(config.memory_block_size()),
      integral_offset_(config.observation_size + config.command_history * config.action_size),
      memory_offset_(config.recent_input_size()) {
  config.validate();
  for (const auto tau : config.input_memory) {
    alpha_.push_back(static_cast<float>(1.0 / static_cast<double>(tau)));
  }
  sums_.assign(alpha_.size() * static_cast<std::size_t>(block_size_), 0.0F);
  weights_.assign(alpha_.size(), 0.0F);
}

void InputMemory::apply(float* x, const float* observation) {
  const auto Z = block_size_;
  float* out = x + memory_offset_;
  for (std::size_t k = 0; k < alpha_.size(); ++k) {
    const float a = alpha_[k];
    float& w = weights_[k];
    w += a * (1.0F - w);
    float* m = sums_.data() + static_cast<std::int64_t>(k) * Z;
    for (std::int64_t i = 0; i < Z; ++i) {
      const float z = i < observation_size_ ? observation[i] : x[integral_offset_ + i - observation_size_];
      m[i] += a * (z - m[i]);
      *out++ = m[i] / w;
    }
  }
}

void InputMemory::clear() {
  std::fill(sums_.begin(), sums_.end(), 0.0F);
  std::fill(weights_.begin(), weights_.end(), 0.0F);
}

InputRows::InputRows(const FeatureConfig& config)
    : observation_size_((config.validate(), config.observation_size)),  // checked before any buffer is sized
      action_size_(config.action_size),
      older_offset_(config.observation_size +
                    (config.command_history + (config.command_integral ? 1 : 0)) * config.action_size),
      pol_lag_(config.pseudo_open_loop),
      pol_(static_cast<std::size_t>(config.pseudo_open_loop > 0 ? config.observation_size : 0), 0.0F),
      older_(static_cast<std::size_t>((config.observation_history - 1) * config.observation_size), 0.0F),
      segments_(config.input_segments),
      block_size_(config.block_input_size()),
      history_(config),
      memory_(config) {}

void InputRows::place_in_segment(float* x) {
  const auto segment = std::upper_bound(segments_.begin(), segments_.end(), frame_) - segments_.begin();
  float* block = x + segment * block_size_;
  if (segment > 0) {
    std::copy(x, x + block_size_, block);
    std::fill(x, block, 0.0F);
  }
  std::fill(block + block_size_, x + static_cast<std::int64_t>(segments_.size() + 1) * block_size_, 0.0F);
}

const float* InputRows::pseudo_open_loop(const float* x) {
  // u_{t-k} = u_{t-1} - (a_{t-1} + ... + a_{t-k+1}): the integral less the k - 1 newest commands
  const float* commands = x + observation_size_;
  const float* integral = x + older_offset_ - action_size_;  // the last action_size values before o_{t-1}
  constexpr auto kLambdaDPerRad = static_cast<float>(1.0 / (std::numbers::pi / 2.0));  // as 1 / units::kRadPerLambdaD
  for (std::int64_t i = 0; i < observation_size_; ++i) {
    float u = integral[i];
    for (std::int64_t j = 0; j + 1 < pol_lag_; ++j) u -= commands[j * action_size_ + i];
    pol_[static_cast<std::size_t>(i)] = x[i] + kLambdaDPerRad * u;
  }
  return pol_.data();
}

}  // namespace aorl::rt
