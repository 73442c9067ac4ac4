#pragma once
// The recurrent actor and critic of the paper (section 3.1.1), in LibTorch.
//
// Both networks read the state s_t = (o_t, a_{t-1}) through an LSTM cell (with command_history = k > 1, the state
// holds the last k commands, s_t = (o_t, a_{t-1}, ..., a_{t-k}), a_{<0} = 0):
//   actor:  LSTM(lstm_size) -> FC(hidden_size), ReLU -> action_size outputs, tanh, scaled to +-action_limit
//   critic: LSTM(lstm_size), its output concatenated with a_t -> FC(hidden_size), ReLU -> 1 linear output Q(h_t, a_t)
// The critic's LSTM does not see a_t, so its features can be computed once per sequence and reused for any action
// (the actor update evaluates the critic's head at a_t = pi(h_t) on the same features).
//
// Tensors are time-major: a sequence is [T, B, features]; one step is [B, features]. Observations are in lambda/D,
// actions in rad RMS. Nothing here assumes the observation or action size.

#include <algorithm>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <torch/torch.h>

namespace aorl::rl {

/// The activation of the LSTM's recurrent gates (input, forget, output). The cell input and the cell output use tanh.
enum class GateActivation {
  kHardSigmoidKeras,  ///< clip(0.2 x + 0.5, 0, 1): Keras 2's hard_sigmoid, the paper's (default).
  kHardSigmoidTorch,  ///< clip(x / 6 + 0.5, 0, 1): torch.nn.functional.hardsigmoid.
  kSigmoid,           ///< The standard logistic sigmoid 1 / (1 + exp(-x)).
};

/// "hard_sigmoid_keras", "hard_sigmoid_torch" or "sigmoid".
std::string to_string(GateActivation activation);

/// Inverse of to_string; throws aorl::Error naming the accepted values.
GateActivation parse_gate_activation(std::string_view name);

/// Applies the gate activation elementwise.
torch::Tensor gate(const torch::Tensor& x, GateActivation activation);

/// The architecture of the actor and the critic; stored in checkpoints and policies and checked on load.
struct NetworkConfig {
  std::int64_t observation_size = 2;  ///< Components of o_t.
  std::int64_t action_size = 2;       ///< Components of a_t.
  std::int64_t lstm_size = 64;        ///< LSTM units (paper: 64).
  std::int64_t hidden_size = 64;      ///< Units of the fully connected layer (paper: 64).
  GateActivation gate_activation = GateActivation::kHardSigmoidKeras;  ///< Recurrent gate activation.
  double action_limit = 1.0;          ///< The actor's tanh output is scaled to +-this, rad RMS (paper: 1 rad).
  /// Output layers (actor and critic) are initialised U(-output_init, output_init), biases included, as in DDPG;
  /// 0 keeps the Keras default (Glorot-uniform weights, zero bias), which is the paper's.
  double output_init = 0.0;
  /// The networks divide observations by observation_scale (lambda/D) and actions, as inputs, by action_scale (rad
  /// RMS) before using them, so that inputs of a loop with small signals (the lab: ~0.05 lambda/D, 0.16 rad) are of
  /// order one. 1 and 1 (the paper's, and the default) use them as they are.
  double observation_scale = 1.0;
  double action_scale = 1.0;
  /// Past commands in the state: s_t = (o_t, a_{t-1}, ..., a_{t-k}) for k = command_history (1, the paper's: a_{t-1}
  /// only). Commands before the episode start are zero. With k >= the servo lag, the commands not yet seen in o_t
  /// are inputs instead of something the LSTM must remember.
  std::int64_t command_history = 1;
  /// Past observations in the state: with k = observation_history > 1 the state also holds o_{t-1}, ..., o_{t-k+1}
  /// (zero before the episode start), after the commands (and their sum), so that a predictor of the disturbance
  /// from its last k values is a linear function of the inputs. 1 (the paper's) = o_t only. Not in the paper.
  std::int64_t observation_history = 1;
  /// Whether the state also holds the sum of the commands since the episode start, u_{t-1} = a_0 + ... + a_{t-1}
  /// (scaled as an action): the corrector's position as the controller commanded it. With it the pseudo-open-loop
  /// measurement (o_t plus the correction in place, the disturbance itself) is a linear function of the inputs, where
  /// the paper's state leaves the LSTM to integrate the commands in its memory. false = the paper's state.
  bool command_integral = false;
  /// Long-memory inputs (needs command_integral): for each time constant tau (frames, >= 1) the state also holds the
  /// exponentially weighted averages of o_t and of u_{t-1} since the episode start (InputMemory), so that the networks
  /// see the disturbance's slow part over thousands of frames without carrying it through the LSTM and truncated BPTT.
  /// Empty = the paper's state. Not in the paper.
  std::vector<std::int64_t> input_memory;
  /// Pseudo-open-loop inputs: with k > 0 the older observations and the averages of input_memory hold
  /// p_t = o_t + u_{t-k} / (pi/2), the observation plus the correction in place (the command integral k frames back,
  /// in lambda/D by the integrator's calibration): the disturbance itself where o_t first shows a command k frames
  /// later, whatever the controller. The averages then hold p alone, not the commands'. Needs command_integral,
  /// command_history >= k - 1 and observation_size = action_size. 0 = the observations as measured. Not in the
  /// paper.
  std::int64_t pseudo_open_loop = 0;
  /// Segments of the episode: with boundaries b_1 < ... < b_n (frames since the episode start) the state is n + 1
  /// blocks of the inputs above, and in frames b_{s-1} <= t < b_s (b_0 = 0, b_{n+1} = infinity) block s holds them and
  /// the others are zero. A linear map of the state is then one map per segment: e.g. with [6000] one for the frames
  /// where the averages of input_memory (up to 1000 frames) are still settling and one for the settled frames, which
  /// a single map for all frames fits only as a compromise. Empty = one block for every frame. Not in the paper.
  std::vector<std::int64_t> input_segments;
  /// Whether the actor adds a linear map of its inputs to its output layer's pre-activation (a skip path past the LSTM
  /// and the FC layer, no bias, zero at initialisation): pi = limit * tanh(out(relu(fc(h_t))) + S x_t). With the
  /// command integral and input memory, a linear predictive controller's command is nearly such a map of the inputs,
  /// which the skip path then holds exactly while the LSTM learns what is not linear. The critic has none. false =
  /// the paper's actor. Not in the paper.
  bool actor_skip = false;

  /// Whether observation_scale or action_scale is not 1.
  bool scales_inputs() const { return observation_scale != 1.0 || action_scale != 1.0; }

  /// Inputs of the LSTMs before the averages of input_memory: observation_size + (command_history +
  /// command_integral) * action_size + (observation_history - 1) * observation_size.
  std::int64_t recent_input_size() const {
    return observation_size + (command_history + (command_integral ? 1 : 0)) * action_size +
           (observation_history - 1) * observation_size;
  }
  /// Inputs per time constant of input_memory: the averages of o (or p) and, unless pseudo_open_loop, of u.
  std::int64_t memory_block_size() const { return observation_size + (pseudo_open_loop > 0 ? 0 : action_size); }
  /// Inputs of one block: recent_input_size() + input_memory.size() * memory_block_size().
  std::int64_t block_input_size() const {
    return recent_input_size() + static_cast<std::int64_t>(input_memory.size()) * memory_block_size();
  }
  /// Inputs of the LSTMs: block_input_size() * (1 + input_segments.size()).
  std::int64_t input_size() const {
    return block_input_size() * (1 + static_cast<std::int64_t>(input_segments.size()));
  }

  /// One line, e.g. "obs=2 act=2 lstm=64 fc=64 gate=hard_sigmoid_keras limit=1", followed by
  /// " obs_scale=.. act_scale=.." when inputs are scaled, " hist=k" when command_history is not 1, " integral=1"
  /// with the command integral, " obs_hist=k" when observation_history is not 1, " memory=10,100" with
  /// input_memory, " pol=k" with pseudo_open_loop, " seg=6000" with input_segments and " skip=1" with the actor's
  /// skip path; equal strings mean compatible files.
  std::string describe() const;

  /// Inverse of describe() (output_init is not part of it and is left at its default); throws
  /// aorl::Error on a malformed string.
  static NetworkConfig parse(std::string_view description);
};

/// The commands of the state, newest first: after push(a_{t-1}), write() gives (a_{t-1}, ..., a_{t-k}) with zeros
/// for commands before the last clear(), then, with `integral`, their sum since the last clear() (summed in float in
/// the order they came, as ReplayBuffer does). What an acting controller keeps between frames.
class CommandHistory {
 public:
  CommandHistory(std::int64_t action_size, std::int64_t length, bool integral = false)
      : action_size_(action_size),
        values_(static_cast<std::size_t>(action_size * length), 0.0F),
        sum_(integral ? static_cast<std::size_t>(action_size) : 0, 0.0F) {}
  /// For the inputs of the networks of `config`.
  explicit CommandHistory(const NetworkConfig& config)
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

/// The long-memory inputs of NetworkConfig::input_memory: for each time constant tau, with alpha = 1 / tau, the
/// bias-corrected exponentially weighted averages m_t / w_t,
///   m_t = m_{t-1} + alpha (z_t - m_{t-1}),  w_t = w_{t-1} + alpha (1 - w_{t-1}),  m_{-1} = w_{-1} = 0,
/// of z_t = (o_t, u_{t-1}) (the observation and the command integral of the same input row), in float: a weighted mean
/// of the frames since the last clear() whose weights fall by e over tau frames (z_0 itself at the first frame).
/// Acting controllers and the replay buffer both run it on each input row in frame order.
class InputMemory {
 public:
  explicit InputMemory(const NetworkConfig& config);

  /// Updates the averages with row x's o_t and u_{t-1} and writes them after its recent inputs, (m_tau1(o),
  /// m_tau1(u), m_tau2(o), ...); x holds config.input_size() floats. Nothing to do without input_memory.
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

/// The input rows x_t = (o_t, the commands of CommandHistory, the older observations, the averages of InputMemory)
/// of the networks of a NetworkConfig, built frame by frame: the one way collection, the replay buffer and an acting
/// policy assemble them (bit-identical rows in all three). Per frame: write(o_t, x_t), act, then push(a_t).
class InputRows {
 public:
  explicit InputRows(const NetworkConfig& config);

  /// Writes x_t (input_size() floats) into `dst`: o_t (observation_size values, as float), the commands pushed since
  /// the last clear(), the observations o_{t-1} .. o_{t-k+1} written since then (zero before), and the averages
  /// updated with this row; o_t then becomes the newest older observation. With pseudo_open_loop the older
  /// observations and the averages are of p_t (NetworkConfig::pseudo_open_loop) in place of o_t. With input_segments
  /// that block goes to this row's segment (rows count from clear()), the others zero.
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

 private:
  // p_t of the row x whose o_t and commands are written, into pol_.
  const float* pseudo_open_loop(const float* x);
  // Moves the block written at the start of x to the block of this frame's segment (NetworkConfig::input_segments)
  // and zeroes the others.
  void place_in_segment(float* x);

  std::int64_t observation_size_;
  std::int64_t action_size_;
  std::int64_t older_offset_;   // where o_{t-1} goes in a row
  std::int64_t pol_lag_;        // k of NetworkConfig::pseudo_open_loop
  std::vector<float> pol_;      // p_t, empty without pseudo_open_loop
  std::vector<float> older_;    // o_{t-1} .. o_{t-k+1} (or p), newest first
  std::vector<std::int64_t> segments_;  // NetworkConfig::input_segments
  std::int64_t block_size_;     // NetworkConfig::block_input_size()
  std::int64_t frame_ = 0;      // rows written since clear()
  CommandHistory history_;
  InputMemory memory_;
};

/// The recurrent state of an LSTM: h and c, each [B, lstm_size].
struct LstmState {
  torch::Tensor h;
  torch::Tensor c;

  /// A copy that does not share storage or autograd history.
  LstmState detached_clone() const { return {h.detach().clone(), c.detach().clone()}; }
};

/// An LSTM cell written with torch operations so that the gate activation can be chosen (torch::nn::LSTM only has
/// the logistic sigmoid). With z = x W^T + h U^T + b split into four blocks of `hidden` rows in the order
/// input i, forget f, output o, cell candidate g (so that the three gates take one activation call):
///   i, f, o = gate(z_i, z_f, z_o);  g = tanh(z_g);  c' = f c + i g;  h' = o tanh(c').
/// (Keras orders the blocks i, f, g, o and torch::nn::LSTM i, f, g, o too: permute the blocks to exchange weights.)
/// Initialisation follows Keras: Glorot-uniform W, orthogonal U, zero bias except 1 for the forget gate.
class LstmCellImpl : public torch::nn::Module {
 public:
  /// `input_scale` ([input], optional) multiplies every input before the cell uses it (a buffer, saved with it).
  LstmCellImpl(std::int64_t input_size, std::int64_t hidden_size, GateActivation activation,
               const std::vector<double>& input_scale = {});

  /// A zero state for `batch` sequences on the module's device.
  LstmState zero_state(std::int64_t batch) const;

  /// One step: x [B, input] -> the new state (its h is the output).
  LstmState step(const torch::Tensor& x, const LstmState& state) const;

  /// Runs over x [T, B, input] from `state`, which is replaced by the final state; returns h for every step,
  /// [T, B, hidden]. With `keep` ([T, B, 1] of 0/1), the state is set to zero after every step where keep is 0
  /// (used to pad sequences on the left so that the real frames start from the zero state).
  torch::Tensor forward(const torch::Tensor& x, LstmState& state, const torch::Tensor& keep = {}) const;

  std::int64_t hidden_size() const { return hidden_size_; }
  GateActivation activation() const { return activation_; }

  torch::Tensor w_input;      ///< W, [4 hidden, input].
  torch::Tensor w_recurrent;  ///< U, [4 hidden, hidden].
  torch::Tensor bias;         ///< b, [4 hidden].
  torch::Tensor input_scale;  ///< Multiplies x before W; undefined = 1.

 private:
  std::int64_t hidden_size_;
  GateActivation activation_;
};
TORCH_MODULE(LstmCell);

/// The actor pi(h_t): incremental tip/tilt commands in rad RMS, within +-action_limit.
class ActorImpl : public torch::nn::Module {
 public:
  explicit ActorImpl(const NetworkConfig& config);

  /// Actions for a sequence of inputs (o_t, a_{t-1}) [T, B, input] -> [T, B, action]; `state` advances to the end.
  torch::Tensor forward(const torch::Tensor& inputs, LstmState& state);

  /// The action from LSTM outputs [..., lstm] and the inputs of the same steps [..., input] (the layers after the
  /// LSTM, and the skip path).
  torch::Tensor head(const torch::Tensor& lstm_output, const torch::Tensor& inputs);

  /// The output layer's pre-activation without the skip path, out(relu(fc(h))), from LSTM outputs [..., lstm].
  torch::Tensor nonlinear(const torch::Tensor& lstm_output);
  /// The inputs as the skip path reads them (scaled as the LSTM reads them), [..., input].
  torch::Tensor skip_inputs(const torch::Tensor& inputs) const;

  /// One step for acting: input [B, input] -> action [B, action]; `state` advances by one step.
  torch::Tensor step(const torch::Tensor& input, LstmState& state);

  const NetworkConfig& config() const { return config_; }

  LstmCell lstm{nullptr};
  torch::nn::Linear fc{nullptr};
  torch::nn::Linear out{nullptr};
  torch::nn::Linear skip{nullptr};  ///< [action, input], no bias; only with NetworkConfig::actor_skip.

 private:
  NetworkConfig config_;
};
TORCH_MODULE(Actor);

/// The critic Q(h_t, a_t): the expected discounted return (reward units).
class CriticImpl : public torch::nn::Module {
 public:
  explicit CriticImpl(const NetworkConfig& config);

  /// LSTM features of the histories: inputs (o_t, a_{t-1}) [T, B, input] -> [T, B, lstm]; `state` advances.
  torch::Tensor features(const torch::Tensor& inputs, LstmState& state);

  /// Q from features [T, B, lstm] and actions a_t [T, B, action] -> [T, B, 1].
  torch::Tensor head(const torch::Tensor& features, const torch::Tensor& actions);

  /// head(features(inputs, state), actions).
  torch::Tensor forward(const torch::Tensor& inputs, const torch::Tensor& actions, LstmState& state);

  const NetworkConfig& config() const { return config_; }

  LstmCell lstm{nullptr};
  torch::nn::Linear fc{nullptr};
  torch::nn::Linear out{nullptr};

 private:
  NetworkConfig config_;
};
TORCH_MODULE(Critic);

/// Copies every parameter and buffer of `source` into `target` (same architecture), without autograd.
void hard_update(torch::nn::Module& target, const torch::nn::Module& source);

/// target <- tau * source + (1 - tau) * target for every parameter, without autograd (the soft target update).
void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau);

}  // namespace aorl::rl
