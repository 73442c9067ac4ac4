#pragma once
// The observation features of a learned controller: the input row x_t a policy reads at frame t, built frame by frame
// from the observations and the commands. One module for every place that builds them: the RL learners' collection
// and replay, the linear hindsight learner, and the real-time runtime's linear policies. It depends on the C++
// standard library only (no LibTorch, no Eigen), so that the runtime can embed it.
//
// A row holds, in this order (FeatureConfig's keys; the paper's state is the first two, s_t = (o_t, a_{t-1})):
//   o_t                                   observation_size values (lambda/D for the tip/tilt loop)
//   a_{t-1}, ..., a_{t-k}                  k = command_history past commands, newest first (zero before the reset)
//   u_{t-1} = a_0 + ... + a_{t-1}          with command_integral: the corrector's position as commanded
//   o_{t-1}, ..., o_{t-m+1}                m = observation_history (or p, with pseudo_open_loop)
//   for each tau of input_memory           the bias-corrected exponential averages of (o_t, u_{t-1}) (or of p_t)
// and with input_segments this block is repeated once per episode segment, only the current segment's non-zero.
//
// Errors (a configuration the rows cannot be built for) throw aorl::rt::Error at construction; write() and push()
// neither allocate nor throw.

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "aorl/rt/model.hpp"

namespace aorl::rt {

/// What an input row holds (see the file comment). Sizes count values.
struct FeatureConfig {
  std::int64_t observation_size = 2;  ///< Components of o_t.
  std::int64_t action_size = 2;       ///< Components of a_t.
  /// Past commands in the row: (a_{t-1}, ..., a_{t-k}) for k = command_history (1, the paper's: a_{t-1} only).
  std::int64_t command_history = 1;
  /// Observations in the row: o_t and the older o_{t-1} .. o_{t-m+1} for m = observation_history (1 = o_t only).
  std::int64_t observation_history = 1;
  /// Whether the row holds u_{t-1}, the sum of the commands since the reset.
  bool command_integral = false;
  /// Time constants tau (frames, >= 1) of the exponentially weighted averages m_t / w_t,
  /// m_t = m_{t-1} + (z_t - m_{t-1}) / tau, w_t = w_{t-1} + (1 - w_{t-1}) / tau, from zero at the reset, of
  /// z_t = (o_t, u_{t-1}) (needs command_integral), or of p_t alone with pseudo_open_loop. Empty: none.
  std::vector<std::int64_t> input_memory;
  /// k > 0: the older observations and the averages hold p_t = o_t + u_{t-k} / (pi/2), the observation plus the
  /// correction in place k frames back (lambda/D by the integrator's calibration of pi/2 rad RMS per lambda/D): the
  /// disturbance itself where a command shows in o_t k frames later, whichever controller flew. Needs
  /// command_integral, command_history >= k - 1 and observation_size = action_size. 0: the observations as measured.
  std::int64_t pseudo_open_loop = 0;
  /// Ascending frame boundaries b_1 < ... < b_n (frames since the reset): the row is n + 1 blocks, and in frames
  /// b_{s-1} <= t < b_s block s holds the inputs and the others are zero, so that a linear map of the row is one map
  /// per segment. Empty: one block.
  std::vector<std::int64_t> input_segments;

  /// Values before the averages: observation_size + (command_history + command_integral) * action_size +
  /// (observation_history - 1) * observation_size.
  std::int64_t recent_input_size() const {
    return observation_size + (command_history + (command_integral ? 1 : 0)) * action_size +
           (observation_history - 1) * observation_size;
  }
  /// Averages per time constant of input_memory: of o (or p) and, unless pseudo_open_loop, of u.
  std::int64_t memory_block_size() const { return observation_size + (pseudo_open_loop > 0 ? 0 : action_size); }
  /// Values of one block: recent_input_size() + input_memory.size() * memory_block_size().
  std::int64_t block_input_size() const {
    return recent_input_size() + static_cast<std::int64_t>(input_memory.size()) * memory_block_size();
  }
  /// Values of a row: block_input_size() * (1 + input_segments.size()).
  std::int64_t input_size() const {
    return block_input_size() * (1 + static_cast<std::int64_t>(input_segments.size()));
  }

  /// Throws Error naming the key if the rows cannot be built (sizes < 1, a time constant < 1, segment boundaries not
  /// ascending, pseudo_open_loop without what it needs).
  void validate() const;
};

/// The features of a runtime model's inputs (Model's fields of the same names).
FeatureConfig features_of(const Model& model);

/// The commands of the row, newest first: after push(a_{t-1}), write() gives (a_{t-1}, ..., a_{t-k}) with zeros
/// for commands before the last clear(), then, with `integral`, their sum since the last clear() (summed in float in
/// the order they came).
class CommandHistory {
 public:
  CommandHistory(std::int64_t action_size, std::int64_t length, bool integral = false)
      : action_size_(action_size),
        values_(static_cast<std::size_t>(action_size * length), 0.0F),
        sum_(integral ? static_cast<std::size_t>(action_size) : 0, 0.0F) {}
  explicit CommandHistory(const FeatureConfig& config)
      : CommandHistory(config.action_size, config.command_history, config.command_integral) {}

  /// Shifts every command one place older and puts `command` [action_size] first (and adds it to the sum).
  template <class Vector>
  void push(const Vector& command) {
    std::copy_backward(values_.begin(), values_.end() - action_size_, values_.end());
    for (std::int64_t i = 0; i < action_size_; ++i) {
      values_[static_cast<std::size_t>(i)] = static_cast<float>(command[i]);
    }
    for (std::size_t i = 0; i < sum_.size(); ++i) sum_[i] += static_cast<float>(command[static_cast<std::int64_t>(i)]);
  }
  /// All commands and the sum zero (the episode start).
  void clear() {
    std::fill(values_.begin(), values_.end(), 0.0F);
    std::fill(sum_.begin(), sum_.end(), 0.0F);
  }
  /// Copies the length * action_size commands, then the sum (action_size values, with `integral`) to `dst`.
  void write(float* dst) const { std::copy(sum_.begin(), sum_.end(), std::copy(values_.begin(), values_.end(), dst)); }

 private:
  std::int64_t action_size_;
  std::vector<float> values_;
  std::vector<float> sum_;
};

/// The long-memory averages of FeatureConfig::input_memory, in float: for each time constant tau, alpha = 1 / tau,
/// m_t = m_{t-1} + alpha (z_t - m_{t-1}), w_t = w_{t-1} + alpha (1 - w_{t-1}), the row gets m_t / w_t: a weighted mean
/// of the frames since the last clear() whose weights fall by e over tau frames (z_0 itself at the first frame).
class InputMemory {
 public:
  explicit InputMemory(const FeatureConfig& config);

  /// Updates the averages with row x's o_t and u_{t-1} and writes them after its recent inputs, (m_tau1(o),
  /// m_tau1(u), m_tau2(o), ...). Nothing to do without input_memory.
  void apply(float* x) { apply(x, x); }
  /// The same with the observation values taken from `observation` (observation_size floats): with
  /// pseudo_open_loop, p_t, and then the averages are (m_tau1(p), m_tau2(p), ...).
  void apply(float* x, const float* observation);
  /// The episode start: no frame seen.
  void clear();

 private:
  std::int64_t observation_size_;
  std::int64_t block_size_;       // averages per time constant
  std::int64_t integral_offset_;  // where u_{t-1} is in a row
  std::int64_t memory_offset_;    // where the averages go
  std::vector<float> alpha_;      // 1 / tau per time constant
  std::vector<float> sums_;       // m, block_size_ per time constant
  std::vector<float> weights_;    // w per time constant
};

/// The input rows x_t of a FeatureConfig, built frame by frame: the one way collection, the replay buffers and an
/// acting policy assemble them (bit-identical rows in all). Per frame: write(o_t, x_t), act, then push(a_t).
class InputRows {
 public:
  explicit InputRows(const FeatureConfig& config);

  /// Writes x_t (input_size() floats) into `dst`: o_t (as float), the commands pushed since the last clear(), the
  /// observations o_{t-1} .. o_{t-m+1} written since then (zero before), and the averages updated with this row; o_t
  /// then becomes the newest older observation. With pseudo_open_loop the older observations and the averages are of
  /// p_t in place of o_t. With input_segments that block goes to this row's segment (rows count from clear()), the
  /// others zero.
  template <class Observation>
  void write(const Observation& observation, float* dst) {
    for (std::int64_t i = 0; i < observation_size_; ++i) dst[i] = static_cast<float>(observation[i]);
    history_.write(dst + observation_size_);
    const float* seen = pol_.empty() ? dst : pseudo_open_loop(dst);
    if (!older_.empty()) {
      std::copy(older_.begin(), older_.end(), dst + older_offset_);
      std::copy_backward(older_.begin(), older_.end() - observation_size_, older_.end());
      std::copy(seen, seen + observation_size_, older_.begin());
    }
    memory_.apply(dst, seen);
    if (!segments_.empty()) place_in_segment(dst);
    ++frame_;
  }
  /// The command a_t [action_size] of the frame just written, the a_{t-1} of the next row.
  template <class Vector>
  void push(const Vector& command) {
    history_.push(command);
  }
  /// The episode start: no command, no frame seen.
  void clear() {
    history_.clear();
    std::fill(older_.begin(), older_.end(), 0.0F);
    memory_.clear();
    frame_ = 0;
  }
  /// Rows written since clear().
  std::int64_t frame() const { return frame_; }

 private:
  // p_t of the row x whose o_t and commands are written, into pol_.
  const float* pseudo_open_loop(const float* x);
  // Moves the block written at the start of x to the block of this frame's segment and zeroes the others.
  void place_in_segment(float* x);

  std::int64_t observation_size_;
  std::int64_t action_size_;
  std::int64_t older_offset_;           // where o_{t-1} goes in a row
  std::int64_t pol_lag_;                // k of FeatureConfig::pseudo_open_loop
  std::vector<float> pol_;              // p_t, empty without pseudo_open_loop
  std::vector<float> older_;            // o_{t-1} .. o_{t-m+1} (or p), newest first
  std::vector<std::int64_t> segments_;  // FeatureConfig::input_segments
  std::int64_t block_size_;             // FeatureConfig::block_input_size()
  std::int64_t frame_ = 0;              // rows written since clear()
  CommandHistory history_;
  InputMemory memory_;
};

}  // namespace aorl::rt
