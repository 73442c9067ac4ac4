#include "rl_controller.hpp"

#include <cstring>
#include <fstream>

#include "aorl/core/error.hpp"
#ifdef AORL_HAVE_TORCH
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/export.hpp"
#include "aorl/rl/policy.hpp"
#endif

namespace aorl::cli {

namespace fs = std::filesystem;

namespace {

constexpr const char* kRuntimeFile = "policy.aorlrt";  // rl::kRuntimePolicyFile, also without LibTorch
constexpr const char* kTorchFile = "policy.pt";        // rl::kPolicyFile

// Whether `file` starts with the runtime file's magic number.
bool is_runtime_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  char magic[sizeof(rt::kMagic)] = {};
  in.read(magic, sizeof(magic));
  return in && std::memcmp(magic, rt::kMagic, sizeof(magic)) == 0;
}

rt::Model read_runtime_file(const fs::path& file) {
  try {
    return rt::load(file);
  } catch (const rt::Error& e) {
    fail("{}", e.what());
  }
}

}  // namespace

std::string resolve_policy(const std::string& policy) {
  const fs::path p(policy);
  if (fs::is_directory(p) && !fs::exists(p / kTorchFile) && !fs::exists(p / kRuntimeFile) &&
      fs::is_directory(p / "policy")) {
    return (p / "policy").string();  // a training run's folder: its final policy
  }
  return policy;
}

bool runtime_only(const std::string& policy) {
  const fs::path p(policy);
  if (fs::is_directory(p)) return !fs::exists(p / kTorchFile) && fs::is_regular_file(p / kRuntimeFile);
  return fs::is_regular_file(p) && (p.extension() == ".aorlrt" || is_runtime_file(p));
}

RuntimeModel load_runtime_model(const fs::path& policy) {
  if (fs::is_regular_file(policy) && (is_runtime_file(policy) || policy.extension() == ".aorlrt")) {
    return {read_runtime_file(policy), policy.string()};
  }
  const fs::path dir = fs::is_directory(policy) ? policy : policy.parent_path();
  const fs::path runtime_file = dir / kRuntimeFile;
  const fs::path torch_file = fs::is_directory(policy) ? dir / kTorchFile : policy;
  const bool have_runtime = fs::is_regular_file(runtime_file);
  const bool have_torch = fs::is_regular_file(torch_file);
  if (!have_runtime && !have_torch) fail("{}: no {} or {} there", policy.string(), kRuntimeFile, kTorchFile);
  // A runtime file older than the policy it was exported from is stale (the policy was trained further).
  const bool stale = have_runtime && have_torch && fs::last_write_time(runtime_file) < fs::last_write_time(torch_file);
  if (have_runtime && !stale) return {read_runtime_file(runtime_file), runtime_file.string()};
#ifdef AORL_HAVE_TORCH
  return {rl::runtime_model_of_policy(torch_file), "exported on the fly from " + torch_file.string()};
#else
  const std::string why =
      stale ? std::string(kRuntimeFile) + " is older than " + kTorchFile : "no " + std::string(kRuntimeFile);
  fail("{}: {}; this build has no LibTorch to export one from {} (run `aorl export` where LibTorch is available)",
       dir.string(), why, kTorchFile);
#endif
}

nlohmann::json RlController::describe() const {
  nlohmann::json j{{"runtime", runtime}, {"policy_source", source}};
  if (!residual_base.empty()) j["residual_base"] = residual_base;
  if (rt_policy) {
    const rt::Counters& c = rt_policy->policy().counters();
    j["rt_nonfinite_inputs"] = c.nonfinite_inputs;
    j["rt_nonfinite_outputs"] = c.nonfinite_outputs;
    j["rt_clamped_steps"] = c.clamped;
    j["rt_fallback"] = rt::to_string(rt_policy->policy().options().fallback);
  }
  return j;
}

RlController load_rl_controller(const std::string& policy_path, const std::string& requested_runtime,
                                const loop::Environment& env) {
  const std::string policy = resolve_policy(policy_path);
  // A policy that exists only as a runtime file (the linear hindsight-ls policy, or an exported one) runs in the
  // runtime whichever was asked for: it is the same arithmetic.
  const std::string runtime = runtime_only(policy) ? std::string("rt") : requested_runtime;
  RlController out;
  out.runtime = runtime;
  std::size_t observations = 0, actions = 0;
  if (runtime == "rt") {
    RuntimeModel m = load_runtime_model(policy);
    observations = m.model.observation_size;
    actions = m.model.action_size;
    try {
      auto controller = std::make_unique<rt::PolicyController>(
          m.model, rt::Options{}, m.model.linear() ? "hindsight-ls" : "rdpg-rt");
      out.rt_policy = controller.get();
      out.controller = std::move(controller);
    } catch (const rt::Error& e) {
      fail("{}: {}", m.source, e.what());
    }
    out.source = m.source;
  } else if (runtime == "torch") {
#ifdef AORL_HAVE_TORCH
    auto loaded = std::make_unique<rl::RlPolicy>(rl::RlPolicy::load(policy));
    observations = static_cast<std::size_t>(loaded->observation_size());
    if (loaded->base() != nullptr) out.residual_base = loaded->base()->name();
    actions = static_cast<std::size_t>(loaded->network().action_size);
    out.controller = std::move(loaded);
    out.source = (fs::is_directory(policy) ? fs::path(policy) / kTorchFile : fs::path(policy)).string();
#else
    fail("--runtime torch: this build has no LibTorch; use --runtime rt with a policy.aorlrt file");
#endif
  } else {
    fail("--runtime {}: expected torch or rt", runtime);
  }
  if (observations != env.observation_size() || actions != env.action_size()) {
    fail("{}: the policy reads {} observations and writes {} actions, the scenario has {} and {}", out.source,
         observations, actions, env.observation_size(), env.action_size());
  }
  return out;
}

}  // namespace aorl::cli
