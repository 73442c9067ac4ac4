#pragma once
// Loading a trained policy as a controller for the subcommands, through LibTorch (--runtime torch) or through the
// real-time runtime (--runtime rt).

#include <filesystem>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "aorl/control/controller.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/rt/controller.hpp"
#include "aorl/rt/model.hpp"

namespace aorl::cli {

/// "torch" or "rt", the accepted values of --runtime.
inline const char* const kRuntimeHelp =
    "Run the policy with LibTorch (torch) or with the torch-free real-time runtime (rt, float32; uses "
    "DIR/policy.aorlrt, exported on the fly from policy.pt if it is absent or older)";

/// A runtime model and where it came from.
struct RuntimeModel {
  rt::Model model;
  std::string source;  ///< The file read, or "exported on the fly from <policy.pt>".
};

/// The runtime model of `policy`: a runtime file itself; or DIR/policy.aorlrt of a policy directory when it exists
/// and is not older than DIR/policy.pt; otherwise exported in memory from policy.pt (needs LibTorch). Throws
/// aorl::Error naming the file.
RuntimeModel load_runtime_model(const std::filesystem::path& policy);

/// A loaded policy controller.
struct RlController {
  std::unique_ptr<control::Controller> controller;
  std::string runtime;                       ///< "torch" or "rt".
  std::string source;                        ///< The file it was read from.
  rt::PolicyController* rt_policy = nullptr;  ///< The runtime controller when runtime == "rt", for its counters.
  std::string residual_base;  ///< The base controller a residual policy corrects ("predictive", ...); "" = none.

  /// {"runtime", "policy_source", "residual_base" of a residual policy, and for rt the fault counters} for a summary
  /// file.
  nlohmann::json describe() const;
};

/// `policy`, or for a training run's folder (no policy file in it, a policy/ folder beside) its policy/ folder.
std::string resolve_policy(const std::string& policy);

/// Whether `policy` (a folder or a file) is a runtime file only, without a LibTorch policy.pt (a linear policy).
bool runtime_only(const std::string& policy);

/// Loads `policy` (a training run's folder, a policy directory written by `aorl train`, its policy.pt, or a .aorlrt
/// file) for `runtime` ("torch" or "rt"; a policy that is a runtime file only runs in rt), checked against the
/// environment's observation and action sizes. Throws aorl::Error.
RlController load_rl_controller(const std::string& policy, const std::string& runtime, const loop::Environment& env);

}  // namespace aorl::cli
