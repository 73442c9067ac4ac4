// The fuzz targets of the LibTorch files: policy.pt (RlPolicy::load) and checkpoint.pt (Rdpg::load_checkpoint).

#include <filesystem>
#include <fstream>
#include <iterator>

#include "aorl/core/error.hpp"
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg.hpp"
#include "aorl/rl/toy_environment.hpp"
#include "fuzz.hpp"

namespace aorl::fuzz {
namespace {

namespace fs = std::filesystem;

rl::RdpgConfig small_config() {
  rl::RdpgConfig c;
  c.lstm_size = 4;
  c.hidden_size = 4;
  c.batch_size = 2;
  c.sequence_length = 4;
  c.burn_in = 2;
  c.warmup_episodes = 1;
  c.episodes = 1;
  return c;
}

rl::ToyEnvironment& toy() {
  static rl::ToyEnvironment env([] {
    rl::ToyEnvironmentParams p;
    p.episode_length = 8;
    return p;
  }());
  return env;
}

rl::Rdpg& learner() {
  static rl::Rdpg rdpg(small_config(), toy());
  return rdpg;
}

void write_file(const fs::path& file, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

std::vector<std::uint8_t> read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void run_policy(const std::uint8_t* data, std::size_t size) {
  const fs::path file = fs::path(scratch_dir()) / "policy.pt";
  write_file(file, data, size);
  try {
    rl::RlPolicy p = rl::RlPolicy::load(file);
    Eigen::VectorXd o = Eigen::VectorXd::Constant(p.observation_size(), 0.1);
    Eigen::VectorXd previous = Eigen::VectorXd::Zero(p.actor()->config().action_size), action = previous;
    p.act(o, previous, action);
  } catch (const Error&) {
  }
}

void run_checkpoint(const std::uint8_t* data, std::size_t size) {
  const fs::path file = fs::path(scratch_dir()) / "checkpoint.pt";
  write_file(file, data, size);
  try {
    learner().load_checkpoint(file);
  } catch (const Error&) {
  }
}

std::vector<std::vector<std::uint8_t>> policy_seeds() {
  const fs::path dir = fs::path(scratch_dir()) / "seed_policy";
  learner().save_policy(dir);
  auto seed = read_file(dir / rl::kPolicyFile);
  fs::remove_all(dir);
  return {seed};
}

std::vector<std::vector<std::uint8_t>> checkpoint_seeds() {
  const fs::path file = fs::path(scratch_dir()) / "seed_checkpoint.pt";
  learner().save_checkpoint(file);
  auto seed = read_file(file);
  fs::remove(file);
  return {seed};
}

}  // namespace

std::vector<Target> rl_targets() {
  return {{"policy", run_policy, policy_seeds, {"aorl.kind", "actor", "PK"}},
          {"checkpoint", run_checkpoint, checkpoint_seeds, {"aorl.kind", "actor", "PK"}}};
}

}  // namespace aorl::fuzz
