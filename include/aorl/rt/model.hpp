#pragma once
// The runtime policy file: a trained actor in a self-describing binary file that the real-time runtime reads without
// LibTorch. The byte layout is specified in docs/runtime.md ("File format"); in short, all little-endian:
//
//   magic "\x89AORLRT\n" (8 bytes), u32 format version, u32 flags (0; version 3: bit 0 = the command integral;
//   version 4: bit 1 = input memory; version 5: bit 2 = the skip path; version 6: bit 3 = an observation history;
//   version 7: bit 4 = pseudo-open-loop inputs, bit 5 = episode segments, and architecture 2 = linear),
//   u64 total file size,
//   u32 architecture (1 = LSTM -> FC + ReLU -> linear -> tanh), u32 gate activation, u32 observation_size,
//   u32 action_size, u32 lstm_size, u32 hidden_size, u32 description length, u32 command history (version 2; 0 in
//   version 1, which means 1),
//   the description (UTF-8, zero-padded to a multiple of 8 bytes), with flag bit 1 the input memory (u32 count n,
//   then n u32 time constants, zero-padded to a multiple of 8 bytes), with flag bit 3 the observation history (u32 k,
//   u32 0), with flag bit 4 the pseudo-open-loop lag (u32 k, u32 0), with flag bit 5 the segment boundaries (u32
//   count n, then n u32 frames, zero-padded to a multiple of 8 bytes), the float32 arrays in the order of the Model
//   fields below (skip_weight only with flag bit 2), and a CRC-32 (IEEE 802.3, as zlib's crc32) of every byte before it.
//
// Reading a file that is not a runtime policy, is truncated or corrupt, or has a newer format version throws
// aorl::rt::Error naming the file and what is wrong. This module depends on the C++ standard library only.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace aorl::rt {

/// The newest format version this build reads and writes. A model with command_history = 1 is written as version 1
/// (the field at byte 52 then 0, bytes as before), so that older readers still read it; version 2 adds the history,
/// version 3 the command integral (flag kFlagCommandIntegral), version 4 the input memory (flag kFlagInputMemory),
/// version 5 the skip path (flag kFlagSkip), version 6 an observation history (flag kFlagObservationHistory),
/// version 7 the linear architecture, pseudo-open-loop inputs and episode segments. Each model is written in the
/// oldest version that holds it.
inline constexpr std::uint32_t kFormatVersion = 7;

/// Header flag (version 3): the inputs end with the sum of the commands since the reset (Model::command_integral).
inline constexpr std::uint32_t kFlagCommandIntegral = 1;

/// Header flag (version 4): the inputs end with the long-memory averages (Model::input_memory).
inline constexpr std::uint32_t kFlagInputMemory = 2;

/// Header flag (version 5): the model has a skip path, Model::skip_weight, after output_offset.
inline constexpr std::uint32_t kFlagSkip = 4;

/// Header flag (version 6): the inputs hold the older observations o_{t-1} .. o_{t-k+1} (Model::observation_history).
inline constexpr std::uint32_t kFlagObservationHistory = 8;

/// Header flag (version 7): the older observations and the averages are pseudo-open-loop (Model::pseudo_open_loop).
inline constexpr std::uint32_t kFlagPseudoOpenLoop = 16;

/// Header flag (version 7): the inputs are one block per episode segment (Model::input_segments).
inline constexpr std::uint32_t kFlagSegments = 32;

/// Most segment boundaries of a model (a sanity bound against corrupt files).
inline constexpr std::uint32_t kMaxSegments = 64;

/// Most time constants of an input memory, and the longest one, frames (sanity bounds against corrupt files).
inline constexpr std::uint32_t kMaxInputMemory = 64;
inline constexpr std::uint32_t kMaxTimeConstant = 1u << 30;

/// The 8 bytes every runtime policy file starts with (PNG-style: a high-bit byte, then a newline, so that 7-bit or
/// line-ending conversions are detected).
inline constexpr char kMagic[8] = {'\x89', 'A', 'O', 'R', 'L', 'R', 'T', '\n'};

/// The architecture of format versions 1 to 6: LSTM -> FC + ReLU -> linear -> tanh, scaled.
inline constexpr std::uint32_t kArchitectureLstmFcTanh = 1;

/// Version 7: a linear map of the inputs inside the tanh, a_j = output_scale_j tanh(skip_weight_j . x' + out_bias_j)
/// + output_offset_j, no LSTM (lstm_size = hidden_size = 0): the policy of the hindsight least-squares learner.
inline constexpr std::uint32_t kArchitectureLinear = 2;

/// Largest accepted layer width or input size (a sanity bound against corrupt headers).
inline constexpr std::uint32_t kMaxSize = 1u << 16;

/// Largest runtime policy file load() reads, bytes (a sanity bound: a paper-sized policy is about 100 kB).
inline constexpr std::uint64_t kMaxFileBytes = std::uint64_t{1} << 30;

/// An error reading, writing or validating a runtime policy (set-up regime only; the step never throws).
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The activation of the LSTM's recurrent gates i, f, o (the cell candidate and the cell output use tanh). The values
/// are the ones stored in the file.
enum class Gate : std::uint32_t {
  kHardSigmoidKeras = 0,  ///< clip(0.2 x + 0.5, 0, 1), Keras 2's hard_sigmoid (the paper's).
  kHardSigmoidTorch = 1,  ///< clip(x / 6 + 0.5, 0, 1), torch.nn.functional.hardsigmoid.
  kSigmoid = 2,           ///< 1 / (1 + exp(-x)).
};

/// "hard_sigmoid_keras", "hard_sigmoid_torch" or "sigmoid".
std::string to_string(Gate gate);

/// A trained actor, everything the runtime needs. With x = (o_t, a_{t-1}, ..., a_{t-k}[, u_{t-1}][, o_{t-1}, ...]
/// [, averages]) of input_size() components (k = command_history, 1 is the paper's (o_t, a_{t-1}); u_{t-1} = a_0 + ... + a_{t-1} with
/// command_integral; for each time constant tau of input_memory the averages of (o_t, u_{t-1}) z_t / m_t / w_t with
/// m_t = m_{t-1} + (z_t - m_{t-1}) / tau and w_t = w_{t-1} + (1 - w_{t-1}) / tau from zero at the reset, as
/// aorl::rl::InputMemory computes them):
///   x'_k  = (x_k - input_offset_k) * input_scale_k
///   z     = w_input x' + w_recurrent h + bias              blocks of lstm_size rows in the order i, f, o, g
///   i,f,o = gate(z_i, z_f, z_o);  g = tanh(z_g);  c' = f c + i g;  h' = o tanh(c')
///   y     = relu(fc_weight h' + fc_bias)
///   a_j   = output_scale_j * tanh(out_weight_j . y + out_bias_j [+ skip_weight_j . x']) + output_offset_j
/// Matrices are row-major ([rows, columns] below); units of x and a are the loop's (lambda/D, rad RMS for aorl).
struct Model {
  /// kArchitectureLstmFcTanh (the formulas above) or kArchitectureLinear (no LSTM, no FC layer: the skip path and
  /// out_bias inside the tanh; lstm_size and hidden_size 0).
  std::uint32_t architecture = kArchitectureLstmFcTanh;
  std::uint32_t observation_size = 0;  ///< Components of o_t.
  std::uint32_t action_size = 0;       ///< Components of a_t (and of the previous command a_{t-1}).
  std::uint32_t lstm_size = 0;         ///< H, LSTM units.
  std::uint32_t hidden_size = 0;       ///< F, units of the fully connected layer.
  std::uint32_t command_history = 1;   ///< k, commands in x: the policy keeps a_{t-2} .. a_{t-k} itself.
  bool command_integral = false;       ///< x ends with u_{t-1}, the commands' sum since reset (kept by the policy).
  /// k: x also holds o_{t-1} .. o_{t-k+1} after the commands and their sum (kept by the policy, zero after a reset);
  /// 1 = o_t only.
  std::uint32_t observation_history = 1;
  /// Time constants (frames, 1..kMaxTimeConstant) of the averages of (o_t, u_{t-1}) that end x (kept by the
  /// policy); needs command_integral. Empty: none.
  std::vector<std::uint32_t> input_memory;
  /// k > 0: the older observations and the averages hold p_t = o_t + u_{t-k} / (pi/2) (rt::FeatureConfig); needs
  /// command_integral, command_history >= k - 1 and observation_size = action_size. 0: none.
  std::uint32_t pseudo_open_loop = 0;
  /// Ascending segment boundaries, frames since the reset: one block of inputs per segment (rt::FeatureConfig).
  std::vector<std::uint32_t> input_segments;
  Gate gate = Gate::kHardSigmoidKeras;  ///< Recurrent gate activation.
  std::string description;             ///< Free text: architecture line and provenance (not interpreted).

  std::vector<float> input_offset;   ///< [input_size()], subtracted from each input.
  std::vector<float> input_scale;    ///< [input_size()], then multiplied with it.
  std::vector<float> w_input;        ///< [4 H, input_size()].
  std::vector<float> w_recurrent;    ///< [4 H, H].
  std::vector<float> bias;           ///< [4 H].
  std::vector<float> fc_weight;      ///< [F, H].
  std::vector<float> fc_bias;        ///< [F].
  std::vector<float> out_weight;     ///< [action_size, F].
  std::vector<float> out_bias;       ///< [action_size].
  std::vector<float> output_scale;   ///< [action_size], the tanh's scale (the actor's action limit), action units.
  std::vector<float> output_offset;  ///< [action_size], added last, action units.
  /// [action_size, input_size()]: the skip path, a linear map of the scaled inputs x' added inside the tanh
  /// (aorl::rl::NetworkConfig::actor_skip); empty: none.
  std::vector<float> skip_weight;

  /// (observation_size + (command_history + command_integral) * action_size + (observation_history - 1) *
  /// observation_size + input_memory.size() * (observation_size [+ action_size unless pseudo_open_loop])) *
  /// (1 + input_segments.size()).
  std::uint32_t input_size() const {
    const std::uint32_t block = observation_size + (command_history + (command_integral ? 1u : 0u)) * action_size +
                                (observation_history - 1) * observation_size +
                                static_cast<std::uint32_t>(input_memory.size()) *
                                    (observation_size + (pseudo_open_loop > 0 ? 0u : action_size));
    return block * (1u + static_cast<std::uint32_t>(input_segments.size()));
  }
  /// Whether the architecture is kArchitectureLinear.
  bool linear() const { return architecture == kArchitectureLinear; }

  /// Largest |a_j| the network can produce: |output_scale_j| + |output_offset_j|, action units.
  float output_bound(std::size_t j) const;

  /// Throws Error if a size is out of range (0 or above kMaxSize), an array has the wrong length, or any value is
  /// not finite.
  void validate() const;
};

/// The format version `model` is written in: 7 for a linear model or one with pseudo-open-loop inputs or segments,
/// else 6 with an observation history, else 5 with a skip path, else 4 with an input memory, else 3 with the command integral, else 1 for
/// command_history = 1, else 2.
std::uint32_t format_version(const Model& model);

/// The file bytes of `model` (validated first).
std::vector<std::uint8_t> encode(const Model& model);

/// Parses file bytes; `source` names them in error messages (a file name). Throws Error on a wrong magic number, a
/// newer or unknown version, an unknown architecture or gate, a size mismatch (truncated or trailing bytes), a
/// checksum mismatch or invalid contents.
Model decode(std::span<const std::uint8_t> bytes, std::string_view source = "<memory>");

/// Writes `model` to `file` through a temporary file and a rename (an interrupted write never leaves a partial file
/// under the final name). Throws Error naming the file on failure (an invalid model included).
void save(const Model& model, const std::filesystem::path& file);

/// Reads and decodes `file`, a regular file of at most kMaxFileBytes. Throws Error naming the file.
Model load(const std::filesystem::path& file);

/// A model with weights drawn uniformly in +-sqrt(6 / (fan_in + fan_out)) (Glorot), forget-gate bias 1, unit input
/// scaling and output_scale = action_limit, from a fixed generator seeded with `seed`: for tests and benchmarks.
Model random_model(std::uint32_t observation_size, std::uint32_t action_size, std::uint32_t lstm_size,
                   std::uint32_t hidden_size, Gate gate, float action_limit, std::uint64_t seed,
                   std::uint32_t command_history = 1, bool command_integral = false,
                   std::vector<std::uint32_t> input_memory = {});

/// CRC-32 (IEEE 802.3 polynomial, reflected, as zlib's crc32) of `bytes`.
std::uint32_t crc32(std::span<const std::uint8_t> bytes);

}  // namespace aorl::rt
