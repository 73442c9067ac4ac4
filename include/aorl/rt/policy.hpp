#pragma once
// The real-time policy: a trained actor evaluated in float32 with no LibTorch (the arithmetic is in kernel.hpp).
//
// Set-up (the constructor) allocates everything, validates the model and may throw aorl::rt::Error. After it,
// step() and reset() do not allocate, lock, make system calls or throw, and take a time that does not depend on the
// data. One Policy serves one loop (one thread at a time); run several loops with several Policy objects.
//
// A step, with the ordering of the aorl loop (docs/loop.md): at frame t the caller passes the observation o_t and
// the command a_{t-1} that was actually applied at the previous frame (after any clipping; zero at the first frame),
// and gets a_t. The LSTM state advances by one frame per successful step. A model with a command history k > 1 also
// reads a_{t-2} .. a_{t-k}: the policy keeps the previous commands of its successful steps itself (zero after reset);
// one with the command integral reads their sum since the reset, which the policy keeps the same way.
//
// Faults are counted, never thrown (docs/runtime.md, "Fallback"): a non-finite input component, or a non-finite
// network output (cell state or command), makes the step return a fallback command chosen by Options::fallback; the
// LSTM state (and the command history) is then left as it was before the step, so one bad frame does not poison
// the memory. Every command,
// fallback included, is clamped to +-command_limit per component.

#include <cstdint>
#include <memory>

#include <Eigen/Core>

#include "aorl/rt/features.hpp"
#include "aorl/rt/model.hpp"

namespace aorl::rt {

namespace detail {
struct Network;
}

/// What a step does when its input or its output is not finite.
enum class Fallback : std::uint32_t {
  kHoldLast = 0,    ///< Return the last command this policy returned (zero after reset()).
  kIntegrator = 1,  ///< Return a_j = integrator_gain * command_per_observation * o_j (non-finite o_j taken as 0).
  kZero = 2,        ///< Return zero. For an incremental corrector (the aorl loop) this holds its position.
};

/// "hold_last", "integrator" or "zero".
const char* to_string(Fallback fallback);

/// Inverse of to_string; throws Error naming the accepted values.
Fallback parse_fallback(std::string_view name);

/// Set-up options of a Policy.
struct Options {
  Fallback fallback = Fallback::kHoldLast;  ///< Fault behaviour, see Fallback.
  float integrator_gain = 0.3f;             ///< Dimensionless loop gain g of the kIntegrator fallback.
  /// Command per unit of observation of the kIntegrator fallback, action units per observation unit (pi/2 rad RMS
  /// per lambda/D for the aorl tip/tilt loop). Observation j drives command j; requires observation_size >=
  /// action_size.
  float command_per_observation = 1.57079633f;
  /// Each command component is clamped to +-this, action units; 0 = the model's own bound (Model::output_bound).
  float command_limit = 0.0f;
  /// Supervisor (docs/runtime.md, "Supervisor"; the same rule as control::Supervisor): while some |o_j| exceeds this,
  /// observation units, the step returns the integrator's command a_j = integrator_gain * command_per_observation *
  /// o_j with kSupervised, and hands back after supervise_frames consecutive steps with every |o_j| within it. The
  /// network still runs every step, so its memory follows the real history. 0 = off.
  float supervise_limit = 0.0f;
  std::uint32_t supervise_frames = 10;  ///< In-range steps before the network's command is returned again; >= 1.
};

/// What a step returned.
enum class Status : int {
  kOk = 0,               ///< The network's command.
  kNonFiniteInput = 1,   ///< An observation or previous-command component was NaN or infinite: fallback.
  kNonFiniteOutput = 2,  ///< The network produced a NaN or infinite cell state or command: fallback.
  kSupervised = 3,       ///< The observation is out of the supervisor's range: the integrator's command.
};

/// Counts since construction or reset_counters(); reset() leaves them.
struct Counters {
  std::uint64_t steps = 0;                  ///< step() calls.
  std::uint64_t nonfinite_inputs = 0;       ///< Steps that returned kNonFiniteInput.
  std::uint64_t nonfinite_outputs = 0;      ///< Steps that returned kNonFiniteOutput.
  std::uint64_t clamped = 0;                ///< Steps where at least one command component was clamped.
  std::uint64_t consecutive_fallbacks = 0;  ///< Fallback steps since the last kOk step (a supervisor's trigger).
  std::uint64_t supervised = 0;             ///< Steps that returned kSupervised.
  std::uint64_t takeovers = 0;              ///< Times the supervisor took the loop from the network.
};

class Policy {
 public:
  Policy(const Policy&) = delete;
  Policy& operator=(const Policy&) = delete;
  /// Moving keeps the buffers (a moved-from Policy may only be destroyed).
  Policy(Policy&&) noexcept = default;
  Policy& operator=(Policy&&) noexcept = default;

  /// Copies the weights of `model` (validated) into aligned buffers, runs a few warm-up steps to touch every page,
  /// then resets. Throws Error on an invalid model or options.
  explicit Policy(const Model& model, const Options& options = {});

  /// One frame: `observation` [observation_size()] and `previous_command` [action_size()] in, `command`
  /// [action_size()] out (it may not alias the inputs). Never allocates or throws.
  Status step(const float* observation, const float* previous_command, float* command) noexcept;

  /// Zeroes the LSTM state (h, c) and the held command and gives the loop to the network: the start of an episode.
  void reset() noexcept;

  /// Zeroes the counters.
  void reset_counters() noexcept { counters_ = {}; }

  const Counters& counters() const noexcept { return counters_; }
  const Options& options() const noexcept { return options_; }
  std::uint32_t observation_size() const noexcept { return observation_size_; }
  std::uint32_t action_size() const noexcept { return action_size_; }
  std::uint32_t lstm_size() const noexcept { return lstm_size_; }
  std::uint32_t hidden_size() const noexcept { return hidden_size_; }
  std::uint32_t command_history() const noexcept { return command_history_; }
  /// k of the observation history (Model::observation_history); 1 = o_t only.
  std::uint32_t observation_history() const noexcept { return observation_history_; }
  bool command_integral() const noexcept { return command_integral_; }
  /// Time constants of the input memory (Model::input_memory), frames; empty without one.
  const std::vector<std::uint32_t>& input_memory() const noexcept { return input_memory_; }
  Gate gate() const noexcept { return gate_; }
  /// The clamp of command component j, action units.
  float command_limit(std::uint32_t j) const noexcept { return limit_[j]; }

  /// The LSTM state h and c (for tests and diagnostics).
  Eigen::Map<const Eigen::VectorXf> h() const noexcept { return {xh_ + input_size_, lstm_size_}; }
  Eigen::Map<const Eigen::VectorXf> c() const noexcept { return {c_, lstm_size_}; }

 private:
  detail::Network network() const noexcept;
  // The step of a linear model (Model::linear()): the inputs from rows_, then the map inside the tanh.
  Status step_linear(const float* observation, const float* previous_command, float* command) noexcept;
  // The supervisor's rule and the clamp, after the network's command is in u_.
  Status finish(const float* observation, float* command) noexcept;
  Status fallback(const float* observation, float* command, Status status) noexcept;
  // u_ = integrator_gain * command_per_observation * o (a non-finite o_j gives 0): the kIntegrator fallback and the
  // supervisor's command.
  void integrator_command(const float* observation) noexcept;
  void emit(const float* raw, float* command) noexcept;  // clamps into command, updates last_ and counters

  struct AlignedDelete {
    void operator()(float* p) const noexcept;
  };

  // Constant after construction.
  std::uint32_t observation_size_, action_size_, command_history_;
  std::uint32_t older_size_;  // (command_history_ - 1) * action_size_: the older commands kept in older_
  std::uint32_t observation_history_;
  std::uint32_t older_observations_size_;  // (observation_history_ - 1) * observation_size_, kept in older_obs_
  bool command_integral_;
  std::vector<std::uint32_t> input_memory_;
  std::uint32_t input_size_, lstm_size_, hidden_size_;
  Gate gate_;
  Options options_;
  // Every array below lives in arena_, each starting on a 64-byte boundary (a cache line, and one AVX-512 load).
  std::unique_ptr<float[], AlignedDelete> arena_;
  std::uint32_t w_stride_ = 0, fc_stride_ = 0;  // column strides, floats: 4H and F rounded up to 16
  float* input_offset_ = nullptr;   // [I]
  float* input_scale_ = nullptr;    // [I]
  float* w_ = nullptr;              // [4H, I + H] column-major, stride w_stride_: [w_input | w_recurrent]
  float* bias_ = nullptr;           // [4H]
  float* fc_weight_ = nullptr;      // [F, H] column-major, stride fc_stride_
  float* fc_bias_ = nullptr;        // [F]
  float* out_weight_ = nullptr;     // [A, F] row-major: one dot product per command
  float* out_bias_ = nullptr;       // [A]
  float* output_scale_ = nullptr;   // [A]
  float* output_offset_ = nullptr;  // [A]
  float* skip_ = nullptr;           // [A, I] row-major, the skip path (Model::skip_weight); unused without one
  bool skip_path_ = false;          // the model has a skip path
  float* limit_ = nullptr;          // [A]
  float* memory_alpha_ = nullptr;   // [n], 1 / tau per time constant of the input memory

  // Mutable state: xh_ = (x', h) so that the four gate blocks come from one matrix-vector product.
  float* xh_ = nullptr;    // [I + H]
  float* c_ = nullptr;     // [H]
  float* last_ = nullptr;  // [A], the last command returned
  float* older_ = nullptr; // [(k - 1) A], the previous commands a_{t-2} .. a_{t-k}, unscaled, newest first
  float* sum_ = nullptr;   // [A], a_0 + ... + a_{t-2}, unscaled (with the command integral)
  float* older_obs_ = nullptr;  // [(k_o - 1) O], o_{t-1} .. o_{t-k_o+1}, unscaled, newest first
  float* memory_m_ = nullptr;  // [n (O + A)], the input memory's m_{t-1} per time constant, unscaled
  float* memory_w_ = nullptr;  // [n], its w_{t-1}
  // A linear model's inputs are built by the features module (rows_; rows_saved_ undoes a step whose command is not
  // finite), into row_.
  std::unique_ptr<InputRows> rows_, rows_saved_;
  std::vector<float> row_;
  bool engaged_ = false;   // the supervisor has the loop
  std::uint32_t calm_ = 0; // consecutive in-range steps while engaged
  Counters counters_;

  // Scratch.
  float* z_ = nullptr;       // [4H]
  float* h_next_ = nullptr;  // [H]
  float* c_next_ = nullptr;  // [H]
  float* y_ = nullptr;       // [F]
  float* u_ = nullptr;       // [A]
  float* memory_m_next_ = nullptr;  // [n (O + A)], m_t until the step commits
  float* memory_w_next_ = nullptr;  // [n]
};

}  // namespace aorl::rt
