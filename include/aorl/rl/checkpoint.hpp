#pragma once
// File formats of the RL module: the learner's checkpoint and the trained policy.
//
// Both are torch archives (torch::serialize, a zip file) that begin with a header:
//   "aorl.kind"          "rdpg-checkpoint" or "rl-policy"
//   "aorl.version"       format version (kCheckpointFormatVersion / kPolicyFormatVersion)
//   "aorl.architecture"  NetworkConfig::describe() of the networks inside
//   "aorl.config"        the learner's configuration as TOML (RdpgConfig::to_toml)
// A checkpoint then holds: the modules "actor", "critic", "target_actor", "target_critic"; the optimizers
// "actor_optimizer", "critic_optimizer" (Adam moments and step counts); the replay buffer under "replay/"; the random
// states "rng.exploration", "rng.replay" (std::mt19937_64 text form) and "rng.torch" (torch's CPU generator); the
// counters "counters" [episode, iterations, train_steps, pretrained, best_since_episode, learning_pending,
// dagger_steps] and "counters.wall_s"; and the log as CSV text
// "log". A policy holds the module "actor", and a residual policy (RdpgConfig::residual) its base controller as JSON
// text under "aorl.base".
// Files are written to a temporary name and renamed, so an interrupted write never replaces a good file. Reading a
// truncated file, another kind, another version or another architecture is an aorl::Error naming the file.

#include <cstdint>
#include <filesystem>
#include <string>

#include <torch/torch.h>

namespace aorl::control {
class Controller;
}

namespace aorl::rl {

inline constexpr std::int64_t kCheckpointFormatVersion = 1;
inline constexpr std::int64_t kPolicyFormatVersion = 1;
inline constexpr const char* kCheckpointKind = "rdpg-checkpoint";
inline constexpr const char* kPolicyKind = "rl-policy";
/// The file inside a policy directory.
inline constexpr const char* kPolicyFile = "policy.pt";
/// The key of a residual policy's base controller (control::controller_to_json, as JSON text).
inline constexpr const char* kPolicyBaseKey = "aorl.base";

/// The header of an aorl archive.
struct ArchiveHeader {
  std::string kind;
  std::int64_t version = 0;
  std::string architecture;
  std::string config_toml;
};

/// Writes the header into `archive`.
void write_header(torch::serialize::OutputArchive& archive, const ArchiveHeader& header);

/// Saves `archive` to `file` via a temporary file and a rename; throws aorl::Error on failure.
void save_archive(torch::serialize::OutputArchive& archive, const std::filesystem::path& file);

/// Loads `file` and checks its header: kind and version must equal `expected_kind` and `expected_version`, and the
/// architecture must equal `expected_architecture` unless that is empty. Throws aorl::Error naming the file and
/// what differs. Returns the header through `header` when given.
torch::serialize::InputArchive open_archive(const std::filesystem::path& file, const std::string& expected_kind,
                                            std::int64_t expected_version, const std::string& expected_architecture,
                                            ArchiveHeader* header = nullptr);

/// Reads the header of `file` without checking it (for tools that print what a file holds).
ArchiveHeader read_header(const std::filesystem::path& file);

/// The policy file a user's path names: `policy` itself, or `policy`/kPolicyFile for a policy directory.
std::filesystem::path policy_file(const std::filesystem::path& policy);

/// Writes the policy directory `dir` (made if missing): dir/kPolicyFile with the header, the module `actor` and, for a
/// residual policy, its `base` (control::controller_to_json) under kPolicyBaseKey; and dir/rdpg.toml (`config_toml`).
void write_policy(const std::filesystem::path& dir, const torch::nn::Module& actor, const std::string& architecture,
                  const std::string& config_toml, const control::Controller* base);

/// Loads a module saved under `key` of `archive`; a shape or name mismatch becomes an aorl::Error naming `file`.
void load_module(torch::serialize::InputArchive& archive, const std::string& key, torch::nn::Module& module,
                 const std::filesystem::path& file);

}  // namespace aorl::rl
