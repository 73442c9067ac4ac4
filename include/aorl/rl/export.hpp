#pragma once
// Export of a trained actor to the runtime policy file (aorl/rt/model.hpp), which the real-time runtime reads
// without LibTorch. Only the actor's public API is used: its NetworkConfig, the LSTM cell's w_input, w_recurrent
// and bias (rows already in the runtime's block order i, f, o, g), and the fc and out layers.

#include <filesystem>
#include <string>

#include "aorl/rl/networks.hpp"
#include "aorl/rt/model.hpp"

namespace aorl::rl {

/// The file written beside policy.pt in a policy directory.
inline constexpr const char* kRuntimePolicyFile = "policy.aorlrt";

/// The runtime model of `actor` (any device; the weights are copied to float32 on the CPU). The inputs are used
/// unscaled (offset 0, scale 1) and the output scale is the actor's action_limit, exactly as ActorImpl::step.
/// `provenance` is appended to the description (e.g. the source file).
rt::Model to_runtime_model(const Actor& actor, const std::string& provenance = "");

/// The runtime gate value of a GateActivation.
rt::Gate to_runtime_gate(GateActivation activation);

/// Loads a policy (directory or policy.pt, as RlPolicy::load) and returns its runtime model; throws aorl::Error.
rt::Model runtime_model_of_policy(const std::filesystem::path& policy);

/// Exports a policy to `out` (default when empty: DIR/policy.aorlrt beside the policy file). Returns the path
/// written. Throws aorl::Error naming the file on failure.
std::filesystem::path export_policy(const std::filesystem::path& policy, const std::filesystem::path& out = {});

}  // namespace aorl::rl
