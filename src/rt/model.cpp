#include "aorl/rt/model.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <system_error>

namespace aorl::rt {

static_assert(std::endian::native == std::endian::little, "the runtime file reader assumes a little-endian host");
static_assert(sizeof(float) == 4 && std::numeric_limits<float>::is_iec559, "the runtime needs IEEE-754 float32");

std::string to_string(Gate gate) {
  switch (gate) {
    case Gate::kHardSigmoidKeras: return "hard_sigmoid_keras";
    case Gate::kHardSigmoidTorch: return "hard_sigmoid_torch";
    case Gate::kSigmoid: return "sigmoid";
  }
  return "unknown";
}

float Model::output_bound(std::size_t j) const { return std::fabs(output_scale[j]) + std::fabs(output_offset[j]); }

namespace {

// Fixed header: magic, then 12 u32/u64 fields (see model.hpp), 56 bytes in all.
constexpr std::size_t kHeaderBytes = 56;
constexpr std::size_t kChecksumBytes = 4;

std::size_t padded(std::size_t n) { return (n + 7) / 8 * 8; }

// The arrays of a model in file order, with their expected lengths.
struct ArrayRef {
  const char* name;
  std::size_t length;
};

// The network's inputs, (observation_size + (command_history + command_integral) * action_size +
// (observation_history - 1) * observation_size + memory * (observation_size [+ action_size without pseudo-open-loop
// inputs])) * (1 + segments) (no overflow).
std::size_t input_count(std::uint32_t obs, std::uint32_t act, std::uint32_t history, bool integral,
                        std::uint32_t observations, std::size_t memory, bool pseudo_open_loop = false,
                        std::size_t segments = 0) {
  const std::size_t block = std::size_t{obs} + (std::size_t{history} + (integral ? 1 : 0)) * act +
                            (std::size_t{observations} - 1) * obs +
                            memory * (std::size_t{obs} + (pseudo_open_loop ? 0 : act));
  return block * (1 + segments);
}

std::size_t input_count(const Model& m) {
  return input_count(m.observation_size, m.action_size, m.command_history, m.command_integral, m.observation_history,
                     m.input_memory.size(), m.pseudo_open_loop > 0, m.input_segments.size());
}

// Bytes of the pseudo-open-loop block (u32 k, u32 0); none for k = 0.
std::size_t pseudo_open_loop_bytes(std::uint32_t k) { return k == 0 ? 0 : 8; }

// Bytes of the observation history block (u32 k, u32 0); none for k = 1.
std::size_t observation_history_bytes(std::uint32_t observations) { return observations == 1 ? 0 : 8; }

// Bytes of the input memory block: count and time constants, padded; none without the memory. The segment block
// has the same shape.
std::size_t memory_bytes(std::size_t memory) { return memory == 0 ? 0 : padded(4 * (1 + memory)); }

// The skip path's array has length 0 in a model without one.
std::array<ArrayRef, 12> array_layout(std::size_t input, std::uint32_t act, std::uint32_t lstm, std::uint32_t fc,
                                      bool skip) {
  const std::size_t I = input, H = lstm, F = fc, A = act;
  return {{{"input_offset", I},
           {"input_scale", I},
           {"w_input", 4 * H * I},
           {"w_recurrent", 4 * H * H},
           {"bias", 4 * H},
           {"fc_weight", F * H},
           {"fc_bias", F},
           {"out_weight", A * F},
           {"out_bias", A},
           {"output_scale", A},
           {"output_offset", A},
           {"skip_weight", skip ? A * I : 0}}};
}

template <typename M>
auto arrays_of(M& m) {
  return std::array{&m.input_offset, &m.input_scale, &m.w_input,      &m.w_recurrent,   &m.bias,
                    &m.fc_weight,    &m.fc_bias,     &m.out_weight,   &m.out_bias,      &m.output_scale,
                    &m.output_offset, &m.skip_weight};
}

std::string where(std::string_view source) { return std::string(source) + ": "; }

void check_sizes(const Model& m, std::string_view source) {
  const std::uint32_t obs = m.observation_size, act = m.action_size, history = m.command_history;
  const std::uint32_t observations = m.observation_history;
  const bool integral = m.command_integral;
  const std::vector<std::uint32_t>& memory = m.input_memory;
  if (m.architecture != kArchitectureLstmFcTanh && m.architecture != kArchitectureLinear) {
    throw Error(where(source) + "unknown architecture " + std::to_string(m.architecture) +
                " (this build knows 1 = lstm_fc_tanh, 2 = linear)");
  }
  // A linear model has no LSTM and no FC layer.
  const bool linear = m.architecture == kArchitectureLinear;
  if (linear && (m.lstm_size != 0 || m.hidden_size != 0)) {
    throw Error(where(source) + "a linear model has lstm_size = hidden_size = 0, not " + std::to_string(m.lstm_size) +
                " and " + std::to_string(m.hidden_size));
  }
  const std::pair<const char*, std::uint32_t> sizes[] = {{"observation_size", obs},       {"action_size", act},
                                                         {"lstm_size", linear ? 1 : m.lstm_size},
                                                         {"hidden_size", linear ? 1 : m.hidden_size},
                                                         {"command_history", history},    {"observation_history",
                                                                                            observations}};
  for (const auto& [name, value] : sizes) {
    if (value < 1 || value > kMaxSize) {
      throw Error(where(source) + name + " = " + std::to_string(value) + " is out of range (1.." +
                  std::to_string(kMaxSize) + ")");
    }
  }
  if (memory.size() > kMaxInputMemory) {
    throw Error(where(source) + "input memory of " + std::to_string(memory.size()) + " time constants (at most " +
                std::to_string(kMaxInputMemory) + ")");
  }
  for (std::size_t k = 0; k < memory.size(); ++k) {
    if (memory[k] < 1 || memory[k] > kMaxTimeConstant) {
      throw Error(where(source) + "input memory time constant " + std::to_string(k) + " = " +
                  std::to_string(memory[k]) + " frames is out of range (1.." + std::to_string(kMaxTimeConstant) + ")");
    }
  }
  if (!memory.empty() && !integral) throw Error(where(source) + "an input memory needs the command integral");
  if (m.input_segments.size() > kMaxSegments) {
    throw Error(where(source) + std::to_string(m.input_segments.size()) + " segment boundaries (at most " +
                std::to_string(kMaxSegments) + ")");
  }
  for (std::size_t k = 0; k < m.input_segments.size(); ++k) {
    if (m.input_segments[k] < 1 || (k > 0 && m.input_segments[k] <= m.input_segments[k - 1])) {
      throw Error(where(source) + "segment boundaries must be ascending frames >= 1 (boundary " + std::to_string(k) +
                  " = " + std::to_string(m.input_segments[k]) + ")");
    }
  }
  if (m.pseudo_open_loop > 0 && (!integral || history + 1 < m.pseudo_open_loop || obs != act)) {
    throw Error(where(source) + "pseudo-open-loop inputs of lag " + std::to_string(m.pseudo_open_loop) +
                " need the command integral, command_history >= " + std::to_string(m.pseudo_open_loop - 1) +
                " and observation_size = action_size");
  }
  if (m.pseudo_open_loop > kMaxTimeConstant) {
    throw Error(where(source) + "pseudo-open-loop lag " + std::to_string(m.pseudo_open_loop) + " is out of range");
  }
  if (const std::size_t input = input_count(m); input > kMaxSize) {
    throw Error(where(source) + "input size " + std::to_string(input) +
                " (observation_size + (command_history + command_integral) * action_size + older observations + "
                "input memory) is out of range (1.." + std::to_string(kMaxSize) + ")");
  }
}

// The bytes between the description and the arrays: input memory, observation history, pseudo-open-loop lag,
// segments.
std::size_t block_bytes(const Model& m) {
  return memory_bytes(m.input_memory.size()) + observation_history_bytes(m.observation_history) +
         pseudo_open_loop_bytes(m.pseudo_open_loop) + memory_bytes(m.input_segments.size());
}

std::size_t file_size(const Model& m, std::size_t description, bool skip) {
  std::size_t floats = 0;
  for (const auto& a : array_layout(input_count(m), m.action_size, m.lstm_size, m.hidden_size, skip)) {
    floats += a.length;
  }
  return kHeaderBytes + padded(description) + block_bytes(m) + 4 * floats + kChecksumBytes;
}

// Little-endian writer and bounds-checked reader over a byte buffer.
void put32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) out.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}
void put64(std::vector<std::uint8_t>& out, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) out.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}
void put_bytes(std::vector<std::uint8_t>& out, const void* data, std::size_t n) {
  const std::size_t at = out.size();
  out.resize(at + n);
  if (n > 0) std::memcpy(out.data() + at, data, n);
}
std::uint32_t get32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 | std::uint32_t{p[3]} << 24;
}
std::uint64_t get64(const std::uint8_t* p) { return std::uint64_t{get32(p)} | std::uint64_t{get32(p + 4)} << 32; }

// SplitMix64: a small, fixed, portable generator (the test models must not depend on a library's distributions).
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  // Uniform in [-bound, bound).
  float uniform(double bound) {
    const double u = static_cast<double>(next() >> 11) * 0x1.0p-53;
    return static_cast<float>((2.0 * u - 1.0) * bound);
  }
};

}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xedb88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xffffffffu;
  for (const std::uint8_t b : bytes) c = table[(c ^ b) & 0xffu] ^ (c >> 8);
  return c ^ 0xffffffffu;
}

void Model::validate() const {
  check_sizes(*this, "model");
  if (linear() && skip_weight.empty()) throw Error("model: a linear model needs its skip_weight");
  if (gate != Gate::kHardSigmoidKeras && gate != Gate::kHardSigmoidTorch && gate != Gate::kSigmoid) {
    throw Error("model: unknown gate activation " + std::to_string(static_cast<std::uint32_t>(gate)));
  }
  // A skip path of any length is one (and then must have its full length); none is an empty array.
  const auto layout = array_layout(input_size(), action_size, lstm_size, hidden_size, !skip_weight.empty());
  const auto arrays = arrays_of(*this);
  for (std::size_t k = 0; k < layout.size(); ++k) {
    if (arrays[k]->size() != layout[k].length) {
      throw Error(std::string("model: ") + layout[k].name + " has " + std::to_string(arrays[k]->size()) +
                  " values, expected " + std::to_string(layout[k].length));
    }
    for (std::size_t i = 0; i < arrays[k]->size(); ++i) {
      if (!std::isfinite((*arrays[k])[i])) {
        throw Error(std::string("model: ") + layout[k].name + "[" + std::to_string(i) + "] is not finite");
      }
    }
  }
}

std::uint32_t format_version(const Model& model) {
  if (model.linear() || model.pseudo_open_loop > 0 || !model.input_segments.empty()) return 7;
  if (model.observation_history != 1) return 6;
  if (!model.skip_weight.empty()) return 5;
  if (!model.input_memory.empty()) return 4;
  if (model.command_integral) return 3;
  return model.command_history == 1 ? 1 : 2;
}

std::vector<std::uint8_t> encode(const Model& model) {
  model.validate();
  const std::size_t total = file_size(model, model.description.size(), !model.skip_weight.empty());
  const std::uint32_t version = format_version(model);
  std::vector<std::uint8_t> out;
  out.reserve(total);
  put_bytes(out, kMagic, sizeof(kMagic));
  put32(out, version);
  put32(out, (model.command_integral ? kFlagCommandIntegral : 0) |
                 (model.input_memory.empty() ? 0 : kFlagInputMemory) |
                 (model.skip_weight.empty() ? 0 : kFlagSkip) |
                 (model.observation_history == 1 ? 0 : kFlagObservationHistory) |
                 (model.pseudo_open_loop == 0 ? 0 : kFlagPseudoOpenLoop) |
                 (model.input_segments.empty() ? 0 : kFlagSegments));  // flags (versions 3 to 7 only)
  put64(out, total);
  put32(out, model.architecture);
  put32(out, static_cast<std::uint32_t>(model.gate));
  put32(out, model.observation_size);
  put32(out, model.action_size);
  put32(out, model.lstm_size);
  put32(out, model.hidden_size);
  put32(out, static_cast<std::uint32_t>(model.description.size()));
  put32(out, version == 1 ? 0 : model.command_history);  // version 1: reserved (0)
  put_bytes(out, model.description.data(), model.description.size());
  out.resize(out.size() + padded(model.description.size()) - model.description.size(), 0);
  if (!model.input_memory.empty()) {
    const std::size_t at = out.size();
    put32(out, static_cast<std::uint32_t>(model.input_memory.size()));
    for (const std::uint32_t tau : model.input_memory) put32(out, tau);
    out.resize(at + memory_bytes(model.input_memory.size()), 0);
  }
  if (model.observation_history != 1) {
    put32(out, model.observation_history);
    put32(out, 0);
  }
  if (model.pseudo_open_loop != 0) {
    put32(out, model.pseudo_open_loop);
    put32(out, 0);
  }
  if (!model.input_segments.empty()) {
    const std::size_t at = out.size();
    put32(out, static_cast<std::uint32_t>(model.input_segments.size()));
    for (const std::uint32_t b : model.input_segments) put32(out, b);
    out.resize(at + memory_bytes(model.input_segments.size()), 0);
  }
  for (const std::vector<float>* a : arrays_of(model)) put_bytes(out, a->data(), 4 * a->size());
  put32(out, crc32(out));
  return out;
}

Model decode(std::span<const std::uint8_t> bytes, std::string_view source) {
  const std::string at = where(source);
  // Identity and version first, so that a foreign or newer file gets the most useful message.
  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    throw Error(at + "not an aorl runtime policy file (wrong magic number; export one with `aorl export`)");
  }
  const std::uint8_t* p = bytes.data();
  std::uint32_t version = 0;
  if (bytes.size() >= 12) {
    version = get32(p + 8);
    if (version > kFormatVersion) {
      throw Error(at + "format version " + std::to_string(version) + " is newer than this build reads (up to " +
                  std::to_string(kFormatVersion) + "); update aorl, or export the policy with this version");
    }
    if (version < 1) throw Error(at + "invalid format version 0");
  }
  if (bytes.size() < kHeaderBytes) {
    throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, shorter than the " +
                std::to_string(kHeaderBytes) + "-byte header");
  }
  const std::uint32_t flags = get32(p + 12);
  const std::uint64_t total = get64(p + 16);
  const std::uint32_t architecture = get32(p + 24);
  const std::uint32_t gate = get32(p + 28);
  Model m;
  m.observation_size = get32(p + 32);
  m.action_size = get32(p + 36);
  m.lstm_size = get32(p + 40);
  m.hidden_size = get32(p + 44);
  const std::uint32_t description = get32(p + 48);
  const std::uint32_t history = get32(p + 52);  // reserved (0) in version 1
  const std::uint32_t known_flags = (version >= 3 ? kFlagCommandIntegral : 0) |
                                    (version >= 4 ? kFlagInputMemory : 0) | (version >= 5 ? kFlagSkip : 0) |
                                    (version >= 6 ? kFlagObservationHistory : 0) |
                                    (version >= 7 ? kFlagPseudoOpenLoop | kFlagSegments : 0);
  if ((flags & ~known_flags) != 0 || (version == 1 && history != 0)) {
    throw Error(at + "unknown flags in the header (a newer writer?)");
  }
  m.command_history = version == 1 ? 1 : history;
  m.command_integral = (flags & kFlagCommandIntegral) != 0;
  const bool skip = (flags & kFlagSkip) != 0;
  if (architecture != kArchitectureLstmFcTanh && !(version >= 7 && architecture == kArchitectureLinear)) {
    throw Error(at + "unknown architecture " + std::to_string(architecture) +
                " (this build knows 1 = lstm_fc_tanh and, from version 7, 2 = linear)");
  }
  m.architecture = architecture;
  if (gate > static_cast<std::uint32_t>(Gate::kSigmoid)) {
    throw Error(at + "unknown gate activation " + std::to_string(gate));
  }
  m.gate = static_cast<Gate>(gate);
  if (description > kMaxSize) throw Error(at + "description length " + std::to_string(description) + " is too large");
  // The input memory's time constants, after the description (their count sets the size of the rest).
  const std::size_t memory_at = kHeaderBytes + padded(description);
  if ((flags & kFlagInputMemory) != 0) {
    if (bytes.size() < memory_at + 4) {
      throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, before the input memory");
    }
    const std::uint32_t count = get32(p + memory_at);
    if (count < 1 || count > kMaxInputMemory) {
      throw Error(at + "corrupt input memory: " + std::to_string(count) + " time constants (1.." +
                  std::to_string(kMaxInputMemory) + ")");
    }
    if (bytes.size() < memory_at + 4 * (1 + std::size_t{count})) {
      throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, in the input memory");
    }
    for (std::uint32_t k = 0; k < count; ++k) m.input_memory.push_back(get32(p + memory_at + 4 * (1 + k)));
  }
  // The observation history k, after the input memory.
  const std::size_t observations_at = memory_at + memory_bytes(m.input_memory.size());
  if ((flags & kFlagObservationHistory) != 0) {
    if (bytes.size() < observations_at + 8) {
      throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, before the observation history");
    }
    m.observation_history = get32(p + observations_at);
    if (m.observation_history < 2) {
      throw Error(at + "corrupt observation history " + std::to_string(m.observation_history) + " (a file with the "
                  "flag holds k >= 2)");
    }
  }
  // The pseudo-open-loop lag k, then the segment boundaries, after the observation history.
  const std::size_t pol_at = observations_at + observation_history_bytes(m.observation_history);
  if ((flags & kFlagPseudoOpenLoop) != 0) {
    if (bytes.size() < pol_at + 8) {
      throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, before the pseudo-open-loop lag");
    }
    m.pseudo_open_loop = get32(p + pol_at);
    if (m.pseudo_open_loop < 1) throw Error(at + "corrupt pseudo-open-loop lag 0 (a file with the flag holds k >= 1)");
  }
  const std::size_t segments_at = pol_at + pseudo_open_loop_bytes(m.pseudo_open_loop);
  if ((flags & kFlagSegments) != 0) {
    if (bytes.size() < segments_at + 4) {
      throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, before the segments");
    }
    const std::uint32_t count = get32(p + segments_at);
    if (count < 1 || count > kMaxSegments) {
      throw Error(at + "corrupt segments: " + std::to_string(count) + " boundaries (1.." +
                  std::to_string(kMaxSegments) + ")");
    }
    if (bytes.size() < segments_at + 4 * (1 + std::size_t{count})) {
      throw Error(at + "truncated: " + std::to_string(bytes.size()) + " bytes, in the segments");
    }
    for (std::uint32_t k = 0; k < count; ++k) m.input_segments.push_back(get32(p + segments_at + 4 * (1 + k)));
  }
  check_sizes(m, source);
  const std::size_t expected = file_size(m, description, skip);
  if (total != expected) {
    throw Error(at + "corrupt header: declares " + std::to_string(total) + " bytes, its sizes need " +
                std::to_string(expected));
  }
  if (bytes.size() < expected) {
    throw Error(at + "truncated: " + std::to_string(bytes.size()) + " of " + std::to_string(expected) + " bytes");
  }
  if (bytes.size() > expected) {
    throw Error(at + "unexpected " + std::to_string(bytes.size() - expected) + " trailing bytes after the policy");
  }
  const std::uint32_t stored = get32(p + expected - kChecksumBytes);
  if (crc32(bytes.first(expected - kChecksumBytes)) != stored) {
    throw Error(at + "checksum mismatch (the file is corrupt)");
  }

  std::size_t offset = kHeaderBytes;
  m.description.assign(reinterpret_cast<const char*>(p + offset), description);
  offset += padded(description) + block_bytes(m);
  const auto layout = array_layout(m.input_size(), m.action_size, m.lstm_size, m.hidden_size, skip);
  const auto arrays = arrays_of(m);
  for (std::size_t k = 0; k < layout.size(); ++k) {
    arrays[k]->resize(layout[k].length);
    if (layout[k].length > 0) std::memcpy(arrays[k]->data(), p + offset, 4 * layout[k].length);  // an empty array's data() may be null
    offset += 4 * layout[k].length;
  }
  try {
    m.validate();
  } catch (const Error& e) {
    throw Error(at + e.what());
  }
  return m;
}

void save(const Model& model, const std::filesystem::path& file) {
  std::vector<std::uint8_t> bytes;
  try {
    bytes = encode(model);
  } catch (const Error& e) {
    throw Error(file.string() + ": not written: " + e.what());
  }
  std::error_code ec;
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path(), ec);
  auto tmp = file;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw Error(tmp.string() + ": cannot write");
  }
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw Error("cannot rename " + tmp.string() + " to " + file.string() + ": " + ec.message());
}

Model load(const std::filesystem::path& file) {
  if (file.empty()) throw Error("runtime policy file name is empty");
  // Only a regular file of bounded size: a device such as /dev/zero or a pipe would be read forever.
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw Error(file.string() + ": cannot open (no such file or not readable)");
  }
  if (std::filesystem::is_directory(status)) throw Error(file.string() + ": is a folder, not a runtime policy file");
  if (!std::filesystem::is_regular_file(status)) throw Error(file.string() + ": is not a regular file");
  const auto too_large = [&file] {
    return Error(file.string() + ": larger than " + std::to_string(kMaxFileBytes) + " bytes, not a runtime policy");
  };
  if (std::filesystem::file_size(file, ec) > kMaxFileBytes && !ec) throw too_large();
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file.string() + ": cannot open (no such file or not readable)");
  std::vector<std::uint8_t> bytes;
  std::array<char, 65536> chunk{};
  while (in) {
    in.read(chunk.data(), chunk.size());
    const auto n = static_cast<std::size_t>(in.gcount());
    if (bytes.size() + n > kMaxFileBytes) throw too_large();
    bytes.insert(bytes.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(n));
  }
  if (in.bad()) throw Error(file.string() + ": read error");
  return decode(bytes, file.string());
}

Model random_model(std::uint32_t observation_size, std::uint32_t action_size, std::uint32_t lstm_size,
                   std::uint32_t hidden_size, Gate gate, float action_limit, std::uint64_t seed,
                   std::uint32_t command_history, bool command_integral, std::vector<std::uint32_t> input_memory) {
  Model m;
  m.input_memory = std::move(input_memory);
  m.observation_size = observation_size;
  m.action_size = action_size;
  m.command_history = command_history;
  m.command_integral = command_integral;
  m.lstm_size = lstm_size;
  m.hidden_size = hidden_size;
  m.gate = gate;
  m.description = "random model, seed " + std::to_string(seed);
  const std::size_t I = m.input_size(), H = lstm_size, F = hidden_size, A = action_size;
  SplitMix64 rng{seed};
  auto fill = [&rng](std::vector<float>& v, std::size_t n, double fan_in, double fan_out) {
    const double bound = std::sqrt(6.0 / (fan_in + fan_out));
    v.resize(n);
    for (float& x : v) x = rng.uniform(bound);
  };
  m.input_offset.assign(I, 0.0f);
  m.input_scale.assign(I, 1.0f);
  fill(m.w_input, 4 * H * I, static_cast<double>(I), static_cast<double>(4 * H));
  fill(m.w_recurrent, 4 * H * H, static_cast<double>(H), static_cast<double>(4 * H));
  m.bias.assign(4 * H, 0.0f);
  for (std::size_t k = H; k < 2 * H; ++k) m.bias[k] = 1.0f;  // forget gate
  fill(m.fc_weight, F * H, static_cast<double>(H), static_cast<double>(F));
  m.fc_bias.assign(F, 0.0f);
  fill(m.out_weight, A * F, static_cast<double>(F), static_cast<double>(A));
  m.out_bias.assign(A, 0.0f);
  m.output_scale.assign(A, action_limit);
  m.output_offset.assign(A, 0.0f);
  return m;
}

}  // namespace aorl::rt
