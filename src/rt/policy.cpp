#include "aorl/rt/policy.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <new>
#include <string>
#include <vector>

#include "aorl/rt/kernel.hpp"

namespace aorl::rt {

const char* to_string(Fallback fallback) {
  switch (fallback) {
    case Fallback::kHoldLast: return "hold_last";
    case Fallback::kIntegrator: return "integrator";
    case Fallback::kZero: return "zero";
  }
  return "unknown";
}

Fallback parse_fallback(std::string_view name) {
  for (auto f : {Fallback::kHoldLast, Fallback::kIntegrator, Fallback::kZero}) {
    if (name == to_string(f)) return f;
  }
  throw Error("unknown fallback '" + std::string(name) + "': expected hold_last, integrator or zero");
}

namespace {

void check_options(const Options& o, const Model& m) {
  if (o.fallback != Fallback::kHoldLast && o.fallback != Fallback::kIntegrator && o.fallback != Fallback::kZero) {
    throw Error("runtime options: unknown fallback " + std::to_string(static_cast<std::uint32_t>(o.fallback)));
  }
  if (!std::isfinite(o.integrator_gain) || !std::isfinite(o.command_per_observation)) {
    throw Error("runtime options: integrator_gain and command_per_observation must be finite");
  }
  if (!std::isfinite(o.command_limit) || o.command_limit < 0.0f) {
    throw Error("runtime options: command_limit = " + std::to_string(o.command_limit) +
                " must be finite and >= 0 (0 = the model's bound)");
  }
  if (!std::isfinite(o.supervise_limit) || o.supervise_limit < 0.0f) {
    throw Error("runtime options: supervise_limit = " + std::to_string(o.supervise_limit) +
                " must be finite and >= 0 (0 = no supervisor)");
  }
  if (o.supervise_limit > 0.0f && o.supervise_frames < 1) {
    throw Error("runtime options: supervise_frames must be >= 1");
  }
  if ((o.fallback == Fallback::kIntegrator || o.supervise_limit > 0.0f) && m.observation_size < m.action_size) {
    throw Error("runtime options: the integrator fallback and the supervisor need observation_size >= action_size (" +
                std::to_string(m.observation_size) + " < " + std::to_string(m.action_size) + ")");
  }
}

}  // namespace

void Policy::AlignedDelete::operator()(float* p) const noexcept { ::operator delete[](p, std::align_val_t{64}); }

namespace {

constexpr std::size_t kAlignFloats = 16;  // 64 bytes

std::size_t round_up(std::size_t n) { return (n + kAlignFloats - 1) / kAlignFloats * kAlignFloats; }

}  // namespace

Policy::Policy(const Model& model, const Options& options)
    : observation_size_((model.validate(), model.observation_size)),
      action_size_(model.action_size),
      command_history_(model.command_history),
      older_size_((command_history_ - 1) * action_size_),
      observation_history_(model.observation_history),
      older_observations_size_((observation_history_ - 1) * observation_size_),
      command_integral_(model.command_integral),
      input_memory_(model.input_memory),
      input_size_(model.input_size()),
      lstm_size_(model.lstm_size),
      hidden_size_(model.hidden_size),
      gate_(model.gate),
      options_(options) {
  check_options(options, model);
  if (model.linear()) {
    rows_ = std::make_unique<InputRows>(features_of(model));
    rows_saved_ = std::make_unique<InputRows>(*rows_);
    row_.assign(model.input_size(), 0.0f);
  } else if (model.pseudo_open_loop > 0 || !model.input_segments.empty()) {
    throw Error("runtime: the LSTM policy does not take pseudo-open-loop inputs or episode segments (only a linear "
                "model does)");
  }
  const std::size_t I = input_size_, H = lstm_size_, F = hidden_size_, A = action_size_;
  w_stride_ = static_cast<std::uint32_t>(round_up(4 * H));
  fc_stride_ = static_cast<std::uint32_t>(round_up(F));

  // One zeroed, 64-byte-aligned arena; every array starts on a 64-byte boundary.
  const std::size_t N = input_memory_.size(), M = N * (observation_size_ + A);
  skip_path_ = !model.skip_weight.empty();
  float** arrays[] = {&input_offset_, &input_scale_, &w_,    &bias_,  &fc_weight_, &fc_bias_, &out_weight_,
                      &out_bias_,     &output_scale_, &output_offset_, &limit_,     &xh_,      &c_,
                      &last_,         &older_,        &z_,             &h_next_,    &c_next_,  &y_,
                      &u_,            &sum_,          &memory_alpha_,  &memory_m_,  &memory_w_, &memory_m_next_,
                      &memory_w_next_, &skip_,        &older_obs_};
  const std::size_t sizes[] = {I, I, std::size_t{w_stride_} * (I + H), 4 * H, std::size_t{fc_stride_} * H, F, A * F,
                               A, A, A, A, I + H, H, A, older_size_, 4 * H, H, H, F, A, A, N, M, N, M, N,
                               skip_path_ ? A * I : 0, older_observations_size_};
  static_assert(std::size(arrays) == std::size(sizes));
  std::size_t total = 0;
  for (const std::size_t n : sizes) total += round_up(n);
  arena_.reset(static_cast<float*>(::operator new[](total * sizeof(float), std::align_val_t{64})));
  std::fill_n(arena_.get(), total, 0.0f);
  std::size_t offset = 0;
  for (std::size_t k = 0; k < std::size(arrays); ++k) {
    *arrays[k] = arena_.get() + offset;
    offset += round_up(sizes[k]);
  }

  // Weights, from the file's row-major layout into the layouts the products want.
  std::copy_n(model.input_offset.data(), I, input_offset_);
  std::copy_n(model.input_scale.data(), I, input_scale_);
  for (std::size_t r = 0; r < 4 * H; ++r) {
    for (std::size_t k = 0; k < I; ++k) w_[k * w_stride_ + r] = model.w_input[r * I + k];
    for (std::size_t k = 0; k < H; ++k) w_[(I + k) * w_stride_ + r] = model.w_recurrent[r * H + k];
  }
  std::copy_n(model.bias.data(), 4 * H, bias_);
  for (std::size_t r = 0; r < F; ++r) {
    for (std::size_t k = 0; k < H; ++k) fc_weight_[k * fc_stride_ + r] = model.fc_weight[r * H + k];
  }
  std::copy_n(model.fc_bias.data(), F, fc_bias_);
  std::copy_n(model.out_weight.data(), A * F, out_weight_);
  std::copy_n(model.out_bias.data(), A, out_bias_);
  std::copy_n(model.output_scale.data(), A, output_scale_);
  std::copy_n(model.output_offset.data(), A, output_offset_);
  if (skip_path_) std::copy_n(model.skip_weight.data(), A * I, skip_);
  for (std::size_t j = 0; j < A; ++j) {
    limit_[j] = options.command_limit > 0.0f ? options.command_limit : model.output_bound(j);
  }
  // 1 / tau in float, as aorl::rl::InputMemory computes it (from the double quotient).
  for (std::size_t k = 0; k < N; ++k) memory_alpha_[k] = static_cast<float>(1.0 / input_memory_[k]);

  // Warm-up: touch every buffer and code path once so that the first real step costs what the others do.
  const std::vector<float> zeros(std::max(I, A), 0.0f);
  std::vector<float> out(A);
  for (int k = 0; k < 4; ++k) step(zeros.data(), zeros.data(), out.data());
  reset();
  reset_counters();
}

detail::Network Policy::network() const noexcept {
  detail::Network n;
  n.input = static_cast<int>(input_size_);
  n.lstm = static_cast<int>(lstm_size_);
  n.fc = static_cast<int>(hidden_size_);
  n.action = static_cast<int>(action_size_);
  n.gate = static_cast<std::uint32_t>(gate_);
  n.w = w_;
  n.w_stride = static_cast<int>(w_stride_);
  n.bias = bias_;
  n.fc_weight = fc_weight_;
  n.fc_stride = static_cast<int>(fc_stride_);
  n.fc_bias = fc_bias_;
  n.out_weight = out_weight_;
  n.out_bias = out_bias_;
  n.output_scale = output_scale_;
  n.output_offset = output_offset_;
  n.skip_weight = skip_path_ ? skip_ : nullptr;
  return n;
}

void Policy::reset() noexcept {
  std::fill_n(xh_, input_size_ + lstm_size_, 0.0f);
  std::fill_n(c_, lstm_size_, 0.0f);
  std::fill_n(last_, action_size_, 0.0f);
  std::fill_n(older_, older_size_, 0.0f);
  std::fill_n(sum_, action_size_, 0.0f);
  std::fill_n(older_obs_, older_observations_size_, 0.0f);
  std::fill_n(memory_m_, input_memory_.size() * (observation_size_ + action_size_), 0.0f);
  std::fill_n(memory_w_, input_memory_.size(), 0.0f);
  if (rows_) rows_->clear();
  engaged_ = false;
  calm_ = 0;
}

Status Policy::step_linear(const float* observation, const float* previous_command, float* command) noexcept {
  const std::uint32_t O = observation_size_, A = action_size_, I = input_size_;
  bool finite = true;
  for (std::uint32_t k = 0; k < O; ++k) finite = finite && std::isfinite(observation[k]);
  for (std::uint32_t j = 0; j < A; ++j) finite = finite && std::isfinite(previous_command[j]);
  if (!finite) return fallback(observation, command, Status::kNonFiniteInput);
  // x_t from a_{t-1} and o_t (rt::InputRows pushes the command after a frame; here it comes with the next one), then
  // x' = (x - offset) * scale.
  *rows_saved_ = *rows_;  // same sizes: a copy, no allocation
  rows_->push(previous_command);
  rows_->write(observation, row_.data());
  for (std::uint32_t k = 0; k < I; ++k) xh_[k] = (row_[k] - input_offset_[k]) * input_scale_[k];
  for (std::uint32_t j = 0; j < A; ++j) {
    const float* w = skip_ + std::size_t{j} * I;
    float z = out_bias_[j];
    for (std::uint32_t k = 0; k < I; ++k) z += w[k] * xh_[k];
    u_[j] = output_scale_[j] * std::tanh(z) + output_offset_[j];
    if (!std::isfinite(u_[j])) {
      *rows_ = *rows_saved_;
      return fallback(observation, command, Status::kNonFiniteOutput);
    }
  }
  counters_.consecutive_fallbacks = 0;
  return finish(observation, command);
}

Status Policy::step(const float* observation, const float* previous_command, float* command) noexcept {
  using Eigen::Index;
  const Index O = observation_size_, A = action_size_;
  ++counters_.steps;
  if (rows_) return step_linear(observation, previous_command, command);

  // Inputs x' = (x - offset) * scale into the head of xh_; any non-finite component means fallback, with the LSTM
  // state (the tail of xh_, and c_) untouched.
  float* x = xh_;
  const float* offset = input_offset_;
  const float* scale = input_scale_;
  bool finite = true;
  for (Index k = 0; k < O; ++k) {
    finite = finite && std::isfinite(observation[k]);
    x[k] = (observation[k] - offset[k]) * scale[k];
  }
  for (Index j = 0; j < A; ++j) {
    finite = finite && std::isfinite(previous_command[j]);
    x[O + j] = (previous_command[j] - offset[O + j]) * scale[O + j];
  }
  const Index older = older_size_;  // a_{t-2} .. a_{t-k}, kept from earlier steps
  for (Index k = O + A; k < O + A + older; ++k) x[k] = (older_[k - O - A] - offset[k]) * scale[k];
  if (command_integral_) {  // u_{t-1} = (a_0 + ... + a_{t-2}) + a_{t-1}, in float as the training inputs
    for (Index j = 0, k = O + A + older; j < A; ++j, ++k) {
      x[k] = ((sum_[j] + previous_command[j]) - offset[k]) * scale[k];
    }
  }
  if (!finite) return fallback(observation, command, Status::kNonFiniteInput);
  // o_{t-1} .. o_{t-k+1}, kept from earlier steps, after the commands (and their sum)
  const Index observations_at = O + A + older + (command_integral_ ? A : 0);
  const Index older_observations = older_observations_size_;
  for (Index k = 0; k < older_observations; ++k) {
    const Index at = observations_at + k;
    x[at] = (older_obs_[k] - offset[at]) * scale[at];
  }
  // The input memory: the averages of z = (o_t, u_{t-1}) into memory_*_next_ and, scaled, the tail of x.
  if (!input_memory_.empty()) {
    const Index Z = O + A;
    Index k = observations_at + older_observations;  // after u_{t-1} (which z takes unscaled) and the observations
    for (std::size_t f = 0; f < input_memory_.size(); ++f) {
      const float a = memory_alpha_[f];
      const float w = memory_w_[f] + a * (1.0f - memory_w_[f]);
      memory_w_next_[f] = w;
      const float* m = memory_m_ + static_cast<Index>(f) * Z;
      float* m_next = memory_m_next_ + static_cast<Index>(f) * Z;
      for (Index i = 0; i < Z; ++i, ++k) {
        const float z = i < O ? observation[i] : sum_[i - O] + previous_command[i - O];
        m_next[i] = m[i] + a * (z - m[i]);
        x[k] = (m_next[i] / w - offset[k]) * scale[k];
      }
    }
  }

  // The network (kernel.cpp): LSTM cell, FC + ReLU, output layer, into c_next_, h_next_ and u_.
  if (!detail::forward(network(), xh_, c_, {z_, y_}, c_next_, h_next_, u_)) {
    return fallback(observation, command, Status::kNonFiniteOutput);
  }

  // Commit the new state (h copied next to x'; c by swapping buffers) and emit the command.
  std::copy_n(h_next_, lstm_size_, xh_ + input_size_);
  std::swap(c_, c_next_);
  if (older > 0) {
    std::copy_backward(older_, older_ + older - A, older_ + older);
    std::copy_n(previous_command, A, older_);
  }
  if (command_integral_) {
    for (Index j = 0; j < A; ++j) sum_[j] += previous_command[j];
  }
  if (older_observations > 0) {
    std::copy_backward(older_obs_, older_obs_ + older_observations - O, older_obs_ + older_observations);
    std::copy_n(observation, O, older_obs_);
  }
  if (!input_memory_.empty()) {
    std::swap(memory_m_, memory_m_next_);
    std::swap(memory_w_, memory_w_next_);
  }
  counters_.consecutive_fallbacks = 0;
  return finish(observation, command);
}

Status Policy::finish(const float* observation, float* command) noexcept {
  using Eigen::Index;
  const Index O = observation_size_;
  if (options_.supervise_limit > 0.0f) {
    bool in_range = true;
    for (Index k = 0; k < O; ++k) in_range = in_range && std::abs(observation[k]) <= options_.supervise_limit;
    if (!in_range) {
      if (!engaged_) ++counters_.takeovers;
      engaged_ = true;
      calm_ = 0;
    } else if (engaged_ && ++calm_ >= options_.supervise_frames) {
      engaged_ = false;
    }
    if (engaged_) {
      ++counters_.supervised;
      integrator_command(observation);
      emit(u_, command);
      return Status::kSupervised;
    }
  }
  emit(u_, command);
  return Status::kOk;
}

Status Policy::fallback(const float* observation, float* command, Status status) noexcept {
  ++counters_.consecutive_fallbacks;
  if (status == Status::kNonFiniteInput) {
    ++counters_.nonfinite_inputs;
  } else {
    ++counters_.nonfinite_outputs;
  }
  switch (options_.fallback) {
    case Fallback::kHoldLast: std::copy_n(last_, action_size_, u_); break;
    case Fallback::kIntegrator: integrator_command(observation); break;
    case Fallback::kZero: std::fill_n(u_, action_size_, 0.0f); break;
  }
  emit(u_, command);
  return status;
}

void Policy::integrator_command(const float* observation) noexcept {
  const float k = options_.integrator_gain * options_.command_per_observation;
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(action_size_); ++j) {
    u_[j] = std::isfinite(observation[j]) ? k * observation[j] : 0.0f;
  }
}

void Policy::emit(const float* raw, float* command) noexcept {
  bool clamped = false;
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(action_size_); ++j) {
    const float limit = limit_[j];
    float v = raw[j];
    if (v > limit) {
      v = limit;
      clamped = true;
    } else if (v < -limit) {
      v = -limit;
      clamped = true;
    }
    command[j] = v;
    last_[j] = v;
  }
  if (clamped) ++counters_.clamped;
}

}  // namespace aorl::rt
