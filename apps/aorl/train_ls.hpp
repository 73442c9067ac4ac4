#pragma once
// aorl train --learner hindsight-ls (the default learner): the run around rl::HindsightLs.

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "common.hpp"

namespace aorl::cli {

/// The options of `aorl train` that a hindsight-ls run reads.
struct LinearTrainRequest {
  ScenarioOptions scenario;
  std::vector<std::string> overrides;  ///< --ls key=value
  std::int64_t episodes = -1;          ///< --episodes (hindsight_ls.episodes), -1 = the config's
  std::string seed;                    ///< --seed (hindsight_ls.seed), empty = the config's
  double time_budget = 0.0;            ///< --time-budget, s; 0 = none
  double tune_seconds = 0.0;           ///< --tune-seconds
  bool resume = false;
  std::string bench;
  bool no_report = false;
  std::string out;
  std::chrono::steady_clock::time_point started;  ///< When the command started (the budget counts from there).
};

/// Trains the linear hindsight policy and writes DIR/policy (policy.aorlrt: the runtime's linear model),
/// DIR/policy_best (the policy of the lowest validation RMS), train_log.csv, hindsight_ls.toml and summary.json.
void train_hindsight_ls(const LinearTrainRequest& request);

}  // namespace aorl::cli
