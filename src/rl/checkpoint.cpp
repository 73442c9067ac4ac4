#include "aorl/rl/checkpoint.hpp"

#include <charconv>
#include <fstream>
#include <mutex>
#include <sstream>

#include <ATen/core/Generator.h>
#include <ATen/CPUGeneratorImpl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "aorl/control/serialize.hpp"
#include "aorl/core/error.hpp"
#include "aorl/rl/rdpg.hpp"
#include "aorl/rt/model.hpp"

namespace aorl::rl {

void write_header(torch::serialize::OutputArchive& archive, const ArchiveHeader& header) {
  archive.write("aorl.kind", c10::IValue(header.kind));
  archive.write("aorl.version", c10::IValue(header.version));
  archive.write("aorl.architecture", c10::IValue(header.architecture));
  archive.write("aorl.config", c10::IValue(header.config_toml));
}

namespace {

// The archive key of a module's checksum.
std::string checksum_key(const std::string& key) { return "aorl.crc32." + key; }

// CRC-32 of a module's parameter and buffer names and bytes. torch's archives carry no checksum of their own, so
// without this flipped weight bytes would load silently.
std::int64_t module_checksum(const torch::nn::Module& module) {
  std::vector<std::uint8_t> bytes;
  auto add = [&bytes](const std::string& name, const torch::Tensor& t) {
    bytes.insert(bytes.end(), name.begin(), name.end());
    const torch::Tensor c = t.detach().to(torch::kCPU).contiguous();
    const auto* p = static_cast<const std::uint8_t*>(c.data_ptr());
    bytes.insert(bytes.end(), p, p + c.nbytes());
  };
  for (const auto& p : module.named_parameters()) add(p.key(), p.value());
  for (const auto& b : module.named_buffers()) add(b.key(), b.value());
  return rt::crc32(bytes);
}

// torch's message without its C++ backtrace. Not every torch error is a c10::Error: a missing attribute of a damaged
// archive is a torch::jit::ObjectAttributeError, a plain std::exception.
std::string torch_message(const std::exception& e) {
  if (const auto* c10_error = dynamic_cast<const c10::Error*>(&e)) return c10_error->what_without_backtrace();
  return e.what();
}

// The name of a parameter of `module` holding a NaN or an infinity, or "" if all are finite.
std::string non_finite_parameter(const torch::nn::Module& module) {
  for (const auto& p : module.named_parameters()) {
    if (!torch::isfinite(p.value().detach()).all().item<bool>()) return p.key();
  }
  return "";
}

// Writes `module` under `key`, with its checksum.
void write_module(torch::serialize::OutputArchive& archive, const std::string& key, const torch::nn::Module& module) {
  torch::serialize::OutputArchive sub;
  module.save(sub);
  archive.write(key, sub);
  archive.write(checksum_key(key), c10::IValue(module_checksum(module)));
}

// The whole file's checksum, kept in the zip archive's comment (the last field of the file: zip readers, torch's and
// Python's included, skip it). torch's TorchScript reader is not safe on damaged bytes (a mutated policy.pt crashed
// it inside its type parser), so a file is checked before torch reads any of it.
constexpr std::size_t kEndRecordSize = 22;  // the zip end-of-central-directory record without its comment
constexpr std::string_view kChecksumTag = "aorl-crc32:";
constexpr std::size_t kChecksumCommentSize = kChecksumTag.size() + 8;

// The CRC-32 of the archive as torch wrote it: every byte up to the end record, with a comment length of 0.
std::uint32_t archive_checksum(std::vector<std::uint8_t> bytes) {
  bytes[bytes.size() - 2] = 0;
  bytes[bytes.size() - 1] = 0;
  return rt::crc32(bytes);
}

// Appends the checksum comment to an archive torch wrote (whose end record has no comment).
void append_checksum(std::vector<std::uint8_t>& bytes, const std::filesystem::path& file) {
  const std::size_t n = bytes.size();
  if (n < kEndRecordSize || bytes[n - 22] != 0x50 || bytes[n - 21] != 0x4b || bytes[n - 20] != 0x05 ||
      bytes[n - 19] != 0x06 || bytes[n - 2] != 0 || bytes[n - 1] != 0) {
    fail("cannot write {}: torch wrote an archive without the zip end record expected", file.string());
  }
  const std::string comment = fmt::format("{}{:08x}", kChecksumTag, archive_checksum(bytes));
  bytes[n - 2] = static_cast<std::uint8_t>(comment.size() & 0xff);
  bytes[n - 1] = static_cast<std::uint8_t>(comment.size() >> 8);
  bytes.insert(bytes.end(), comment.begin(), comment.end());
}

// Reads a file written by save_archive() and checks its checksum; returns the bytes torch wrote.
std::vector<std::uint8_t> read_checked_archive(const std::filesystem::path& file) {
  constexpr std::uintmax_t kLargest = std::uintmax_t{16} << 30;  // 16 GiB (a checkpoint holds its replay buffer)
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(file, ec);
  if (ec) fail("{}: cannot read: {}", file.string(), ec.message());
  if (size > kLargest) fail("{}: {} bytes is larger than any aorl archive (at most 16 GiB)", file.string(), size);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  std::ifstream in(file, std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()))) {
    fail("{}: cannot read", file.string());
  }
  const std::size_t n = bytes.size();
  const std::size_t end_record = n >= kEndRecordSize + kChecksumCommentSize ? n - kChecksumCommentSize : 0;
  const std::string tail(bytes.end() - static_cast<std::ptrdiff_t>(std::min(n, kChecksumCommentSize)), bytes.end());
  if (end_record < kEndRecordSize || tail.rfind(kChecksumTag, 0) != 0 ||
      bytes[end_record - 2] != kChecksumCommentSize || bytes[end_record - 1] != 0) {
    fail("{}: not a readable aorl archive: no aorl checksum at its end (truncated, or not written by aorl)",
         file.string());
  }
  std::uint32_t recorded = 0;
  const std::string hex = tail.substr(kChecksumTag.size());
  const auto [ptr, err] = std::from_chars(hex.data(), hex.data() + hex.size(), recorded, 16);
  bytes.resize(end_record);
  if (err != std::errc() || ptr != hex.data() + hex.size() || archive_checksum(bytes) != recorded) {
    fail("{}: not a readable aorl archive: its bytes do not match their checksum (damaged, or changed after aorl "
         "wrote it)",
         file.string());
  }
  bytes[end_record - 2] = 0;
  bytes[end_record - 1] = 0;
  return bytes;
}

}  // namespace

void save_archive(torch::serialize::OutputArchive& archive, const std::filesystem::path& file) {
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  auto tmp = file;
  tmp += ".tmp";
  std::vector<std::uint8_t> bytes;
  try {
    archive.save_to([&bytes](const void* data, std::size_t size) {
      const auto* p = static_cast<const std::uint8_t*>(data);
      bytes.insert(bytes.end(), p, p + size);
      return size;
    });
  } catch (const std::exception& e) {
    fail("cannot write {}: {}", tmp.string(), torch_message(e));
  }
  append_checksum(bytes, file);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) fail("cannot write {}", tmp.string());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) fail("cannot rename {} to {}: {}", tmp.string(), file.string(), ec.message());
}

namespace {

// A message from torch about a damaged file, shown safely: bytes of the file that it quotes are escaped, and it is
// cut to its first 300 characters.
std::string printable_message(const std::string& text) {
  std::string out;
  for (const char c : text) {
    if (out.size() >= 300) {
      out += "...";
      break;
    }
    const auto u = static_cast<unsigned char>(c);
    out += (u >= 0x20 && u < 0x7f) || c == '\n' ? std::string(1, c) : fmt::format("\\x{:02x}", u);
  }
  return out;
}

torch::serialize::InputArchive load_archive(const std::filesystem::path& file) {
  if (!std::filesystem::is_regular_file(file)) fail("{}: no such file", file.string());
  const std::vector<std::uint8_t> bytes = read_checked_archive(file);
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  } catch (const std::exception& e) {
    fail("{}: not a readable aorl archive (truncated, damaged or another format): {}", file.string(),
         printable_message(torch_message(e)));
  }
  return archive;
}

template <typename T>
bool read_value(torch::serialize::InputArchive& archive, const std::string& key, T& out) {
  c10::IValue v;
  try {
    if (!archive.try_read(key, v)) return false;
    if constexpr (std::is_same_v<T, std::string>) {
      if (!v.isString()) return false;
      out = v.toStringRef();
    } else {
      if (!v.isInt()) return false;
      out = v.toInt();
    }
  } catch (const std::exception&) {
    return false;
  }
  return true;
}

ArchiveHeader header_of(torch::serialize::InputArchive& archive, const std::filesystem::path& file) {
  ArchiveHeader h;
  if (!read_value(archive, "aorl.kind", h.kind) || !read_value(archive, "aorl.version", h.version)) {
    fail("{}: not an aorl archive (no aorl.kind / aorl.version header)", file.string());
  }
  read_value(archive, "aorl.architecture", h.architecture);
  read_value(archive, "aorl.config", h.config_toml);
  return h;
}

}  // namespace

ArchiveHeader read_header(const std::filesystem::path& file) {
  auto archive = load_archive(file);
  return header_of(archive, file);
}

std::filesystem::path policy_file(const std::filesystem::path& policy) {
  return std::filesystem::is_directory(policy) ? policy / kPolicyFile : policy;
}

torch::serialize::InputArchive open_archive(const std::filesystem::path& file, const std::string& expected_kind,
                                            std::int64_t expected_version, const std::string& expected_architecture,
                                            ArchiveHeader* header) {
  auto archive = load_archive(file);
  const auto h = header_of(archive, file);
  if (h.kind != expected_kind) fail("{}: is an aorl '{}' file, expected '{}'", file.string(), h.kind, expected_kind);
  if (h.version != expected_version) {
    fail("{}: format version {} is not supported (this build reads version {})", file.string(), h.version,
         expected_version);
  }
  if (!expected_architecture.empty() && h.architecture != expected_architecture) {
    fail("{}: holds networks of architecture '{}', expected '{}'", file.string(), h.architecture,
         expected_architecture);
  }
  if (header) *header = h;
  return archive;
}

void load_module(torch::serialize::InputArchive& archive, const std::string& key, torch::nn::Module& module,
                 const std::filesystem::path& file) {
  // torch's Module::load replaces tensors of another shape silently: compare the shapes against the module's.
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> expected;
  for (const auto& p : module.named_parameters()) expected.emplace_back(p.key(), p.value().sizes().vec());
  try {
    torch::serialize::InputArchive sub;
    archive.read(key, sub);
    module.load(sub);
  } catch (const std::exception& e) {
    fail("{}: cannot load '{}' (missing, damaged or of another architecture): {}", file.string(), key,
         printable_message(torch_message(e)));
  }
  const auto loaded = module.named_parameters();
  for (const auto& [name, shape] : expected) {
    const auto* p = loaded.find(name);
    if (p == nullptr || p->sizes().vec() != shape) {
      fail("{}: '{}' parameter '{}' has shape {} where the declared architecture needs {}", file.string(), key, name,
           p == nullptr ? std::string("(missing)") : fmt::format("{}", fmt::join(p->sizes().vec(), "x")),
           fmt::format("{}", fmt::join(shape, "x")));
    }
  }
  // Files written before the checksums have none; a present one must match.
  c10::IValue sum;
  if (archive.try_read(checksum_key(key), sum) && (!sum.isInt() || sum.toInt() != module_checksum(module))) {
    fail("{}: the '{}' weights do not match their checksum (the file is corrupt)", file.string(), key);
  }
  if (const std::string bad = non_finite_parameter(module); !bad.empty()) {
    fail("{}: '{}' parameter '{}' holds non-finite values (NaN or inf): the network cannot be used", file.string(), key,
         bad);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// The learner's checkpoint

namespace {

std::string rng_state(const Rng& rng) {
  std::ostringstream s;
  s << rng;
  return s.str();
}

void set_rng_state(Rng& rng, const std::string& state, const std::filesystem::path& file) {
  std::istringstream s(state);
  s >> rng;
  if (s.fail()) fail("{}: corrupt random-number state", file.string());
}

torch::Tensor torch_rng_state() {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get_state();
}

void set_torch_rng_state(const torch::Tensor& state) {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  gen.set_state(state);
}

std::string log_csv(const std::vector<EpisodeLog>& log) {
  std::string s;
  for (const auto& r : log) s += episode_log_row(r) + "\n";
  return s;
}

std::vector<EpisodeLog> parse_log(const std::string& text, const std::filesystem::path& file) {
  std::vector<EpisodeLog> out;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream cells(line);
    std::string cell;
    while (std::getline(cells, cell, ',')) f.push_back(cell);
    // 17 fields, wall_s last; 16 in checkpoints written before the bc_distance column (-1, "not measured"), 15 before
    // the supervised-frames column (0), 14 before the settled evaluation column (-1).
    if (f.size() < 14 || f.size() > 17) fail("{}: corrupt training log in checkpoint", file.string());
    const bool settled = f.size() >= 15;
    EpisodeLog r;
    try {
      r.episode = std::stoll(f[0]);
      r.iterations = std::stoll(f[1]);
      r.train_steps = std::stoll(f[2]);
      r.collector = f[3];
      r.sigma_rad = std::stod(f[4]);
      r.length = std::stoll(f[5]);
      r.runaway = f[6] == "1";
      r.rms_lambda_d = std::stod(f[7]);
      r.episode_return = std::stod(f[8]);
      r.critic_loss = std::stod(f[9]);
      r.actor_loss = std::stod(f[10]);
      r.q_mean = std::stod(f[11]);
      r.eval_rms_lambda_d = std::stod(f[12]);
      if (settled) r.eval_settled_rms_lambda_d = std::stod(f[13]);
      if (f.size() >= 16) r.supervised_frames = std::stoll(f[14]);
      if (f.size() == 17) r.bc_distance = std::stod(f[15]);
      r.wall_s = std::stod(f.back());
    } catch (const std::exception&) {
      fail("{}: corrupt training log in checkpoint", file.string());
    }
    out.push_back(r);
  }
  return out;
}

}  // namespace

void Rdpg::save_checkpoint(const std::filesystem::path& file) const {
  torch::serialize::OutputArchive archive;
  write_header(archive, {kCheckpointKind, kCheckpointFormatVersion, network.describe(), config.to_toml()});
  write_module(archive, "actor", *actor);
  write_module(archive, "critic", *critic);
  write_module(archive, "target_actor", *target_actor);
  write_module(archive, "target_critic", *target_critic);
  if (reference_actor) write_module(archive, "reference_actor", *reference_actor);
  auto write_optimizer = [&archive](const std::string& key, const torch::optim::Optimizer& o) {
    torch::serialize::OutputArchive sub;
    o.save(sub);
    archive.write(key, sub);
  };
  write_optimizer("actor_optimizer", *actor_optimizer);
  write_optimizer("critic_optimizer", *critic_optimizer);
  replay.save(archive, "replay/");
  archive.write("rng.exploration", c10::IValue(rng_state(noise.rng())));
  archive.write("rng.replay", c10::IValue(rng_state(replay_rng)));
  archive.write("rng.torch", torch_rng_state());
  archive.write("counters", torch::tensor({counters.episode, counters.iterations, counters.train_steps,
                                           static_cast<std::int64_t>(counters.pretrained), counters.best_since_episode,
                                           static_cast<std::int64_t>(counters.learning_pending), counters.dagger_steps},
                                          torch::kInt64));
  archive.write("counters.wall_s", torch::tensor({counters.wall_s}, torch::kFloat64));
  archive.write("log", c10::IValue(log_csv(log)));
  save_archive(archive, file);
}

void Rdpg::load_checkpoint(const std::filesystem::path& file) {
  ArchiveHeader header;
  auto archive = open_archive(file, kCheckpointKind, kCheckpointFormatVersion, network.describe(), &header);
  // A run that used a removed option (shifted rewards in its replay, a twin critic, another critic head or actor
  // optimizer) cannot be continued by this learner.
  check_retired_rdpg_keys(header.config_toml, file.string() + " (the configuration in its header)");
  // Read everything into temporaries first, so that a failure leaves this learner unchanged.
  Actor new_actor(network), new_target_actor(network);
  Critic new_critic(network), new_target_critic(network);
  load_module(archive, "actor", *new_actor, file);
  load_module(archive, "critic", *new_critic, file);
  load_module(archive, "target_actor", *new_target_actor, file);
  load_module(archive, "target_critic", *new_target_critic, file);
  torch::serialize::InputArchive probe;
  // The initial actor of bc_target = "initial_actor", once it is set (read only by a run that uses it).
  Actor new_reference{nullptr};
  if (config.bc_target == BcTarget::kInitialActor && archive.try_read("reference_actor", probe)) {
    new_reference = Actor(network);
    load_module(archive, "reference_actor", *new_reference, file);
  }
  ReplayBuffer new_replay(network, replay.capacity());
  torch::Tensor counts, wall, torch_rng;
  std::string exploration_rng, replay_rng_state, log_text;
  torch::serialize::InputArchive actor_opt, critic_opt;
  try {
    new_replay.load(archive, "replay/");
    archive.read("counters", counts);
    archive.read("counters.wall_s", wall);
    archive.read("rng.torch", torch_rng);
    archive.read("actor_optimizer", actor_opt);
    archive.read("critic_optimizer", critic_opt);
    c10::IValue v;
    archive.read("rng.exploration", v);
    exploration_rng = v.toStringRef();
    archive.read("rng.replay", v);
    replay_rng_state = v.toStringRef();
    archive.read("log", v);
    log_text = v.toStringRef();
  } catch (const std::exception& e) {
    fail("{}: incomplete checkpoint: {}", file.string(), printable_message(torch_message(e)));
  }
  // (Checkpoints written before best_since_episode existed hold four counters, before learning_pending five, before
  // dagger_steps six.)
  if (counts.numel() < 4 || counts.numel() > 7 || counts.scalar_type() != torch::kInt64 || counts.dim() != 1) {
    fail("{}: corrupt counters", file.string());
  }
  if (wall.numel() != 1 || wall.scalar_type() != torch::kFloat64) fail("{}: corrupt counters.wall_s", file.string());
  if (config.bc_target == BcTarget::kInitialActor && counts[3].item<std::int64_t>() != 0 && !new_reference) {
    fail("{}: rdpg.bc_target = \"initial_actor\", but the run that wrote it kept no initial actor (its bc_target was "
         "\"integrator\"; resume with that value)",
         file.string());
  }
  try {
    // Validate the optimizer states on throw-away optimizers before touching the live ones.
    torch::optim::Adam(new_actor->parameters(), torch::optim::AdamOptions(config.actor_lr)).load(actor_opt);
    torch::optim::Adam(new_critic->parameters(), torch::optim::AdamOptions(config.critic_lr)).load(critic_opt);
  } catch (const std::exception& e) {
    fail("{}: cannot load the optimizer states: {}", file.string(), printable_message(torch_message(e)));
  }
  // The random-number states and the log, parsed into temporaries as well (the torch state on a scratch generator).
  Rng new_exploration_rng = noise.rng(), new_replay_rng = replay_rng;
  set_rng_state(new_exploration_rng, exploration_rng, file);
  set_rng_state(new_replay_rng, replay_rng_state, file);
  try {
    at::make_generator<at::CPUGeneratorImpl>().set_state(torch_rng);
  } catch (const std::exception& e) {
    fail("{}: corrupt torch random-number state: {}", file.string(), printable_message(torch_message(e)));
  }
  std::vector<EpisodeLog> new_log = parse_log(log_text, file);

  // Commit: copy the parameters into the live modules (the optimizers hold references to them).
  hard_update(*actor, *new_actor);
  hard_update(*critic, *new_critic);
  hard_update(*target_actor, *new_target_actor);
  hard_update(*target_critic, *new_target_critic);
  if (new_reference) {
    new_reference->to(device);
    for (auto& p : new_reference->parameters()) p.set_requires_grad(false);
  }
  reference_actor = new_reference;
  try {
    actor_optimizer->load(actor_opt);
    critic_optimizer->load(critic_opt);
  } catch (const std::exception& e) {
    fail("{}: cannot load the optimizer states: {}", file.string(), printable_message(torch_message(e)));
  }
  replay = std::move(new_replay);
  noise.rng() = new_exploration_rng;
  replay_rng = new_replay_rng;
  set_torch_rng_state(torch_rng);
  counters.episode = counts[0].item<std::int64_t>();
  counters.iterations = counts[1].item<std::int64_t>();
  counters.train_steps = counts[2].item<std::int64_t>();
  counters.pretrained = counts[3].item<std::int64_t>() != 0;
  counters.best_since_episode = counts.numel() > 4 ? counts[4].item<std::int64_t>() : 0;
  counters.learning_pending = counts.numel() > 5 && counts[5].item<std::int64_t>() != 0;
  counters.dagger_steps = counts.numel() > 6 ? counts[6].item<std::int64_t>() : 0;
  counters.wall_s = wall.item<double>();
  log = std::move(new_log);
}

void write_policy(const std::filesystem::path& dir, const torch::nn::Module& actor, const std::string& architecture,
                  const std::string& config_toml, const control::Controller* base) {
  // A diverged actor is an error, not a policy that flies open loop.
  if (const std::string bad = non_finite_parameter(actor); !bad.empty()) {
    fail("{}: not written: the actor's parameter '{}' holds non-finite values (NaN or inf; training diverged)",
         (dir / kPolicyFile).string(), bad);
  }
  std::filesystem::create_directories(dir);
  torch::serialize::OutputArchive archive;
  write_header(archive, {kPolicyKind, kPolicyFormatVersion, architecture, config_toml});
  write_module(archive, "actor", actor);
  if (base != nullptr) archive.write(kPolicyBaseKey, c10::IValue(control::controller_to_json(*base).dump()));
  save_archive(archive, dir / kPolicyFile);
  std::ofstream(dir / "rdpg.toml") << config_toml;
}

void Rdpg::save_policy(const std::filesystem::path& dir) const {
  if (config.residual && base == nullptr) {
    fail("rdpg.residual: no base controller to write with the policy {}", dir.string());
  }
  write_policy(dir, *actor, network.describe(), config.to_toml(), config.residual ? base : nullptr);
}

void Rdpg::start_from_policy(const std::filesystem::path& path) {
  const auto file = policy_file(path);
  try {
    auto archive = open_archive(file, kPolicyKind, kPolicyFormatVersion, network.describe());
    load_module(archive, "actor", *actor, file);
  } catch (const Error& e) {
    fail("rdpg.init_policy = '{}': {}", path.string(), e.what());
  }
  actor->to(device);
  hard_update(*target_actor, *actor);
  set_reference_actor();
  counters.pretrained = true;  // the policy takes the place of the integrator pre-training
}

}  // namespace aorl::rl
