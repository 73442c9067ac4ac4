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

#include "aorl/rt/features.hpp"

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

/// The architecture of the actor and the critic; stored in checkpoints and policies and checked on load. The inputs
/// (observation and action sizes, past commands and observations, the command integral, long-memory averages,
/// pseudo-open-loop inputs, episode segments) are the torch-free rt::FeatureConfig's; the LSTMs read its rows.
struct NetworkConfig : rt::FeatureConfig {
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
  /// Whether the actor adds a linear map of its inputs to its output layer's pre-activation (a skip path past the LSTM
  /// and the FC layer, no bias, zero at initialisation): pi = limit * tanh(out(relu(fc(h_t))) + S x_t). With the
  /// command integral and input memory, a linear predictive controller's command is nearly such a map of the inputs,
  /// which the skip path then holds exactly while the LSTM learns what is not linear. The critic has none. false =
  /// the paper's actor. Not in the paper.
  bool actor_skip = false;

  /// Whether observation_scale or action_scale is not 1.
  bool scales_inputs() const { return observation_scale != 1.0 || action_scale != 1.0; }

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

// The input rows of the networks are built by the torch-free features module (aorl/rt/features.hpp).
using rt::CommandHistory;

/// rt::InputMemory of a network's inputs; a configuration it cannot serve throws aorl::Error.
class InputMemory : public rt::InputMemory {
 public:
  explicit InputMemory(const NetworkConfig& config);
};

/// rt::InputRows of a network's inputs; a configuration it cannot serve throws aorl::Error.
class InputRows : public rt::InputRows {
 public:
  explicit InputRows(const NetworkConfig& config);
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
