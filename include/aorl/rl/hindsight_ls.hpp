#pragma once
// The hindsight least-squares learner: a linear policy fitted in closed loop, on its own episodes, toward the
// command that would have cancelled the residual once it arrived. Data-driven and model-free but for the loop's lag
// and the integrator's calibration (pi/2 rad RMS per lambda/D); no critic, no gradient steps, no LSTM. Torch-free.
//
// The policy reads the input rows x_t of rt::FeatureConfig (aorl/rt/features.hpp): o_t, the last commands, their
// sum, the pseudo-open-loop measurements p_t = o_t + u_{t-k} / (pi/2) of the last frames and their long averages,
// one block per episode segment, and commands
//   a_t = L tanh(S x_t),  L = action_limit_rad,
// the linear architecture of the real-time runtime (rt::kArchitectureLinear): the policy flown during training is
// the runtime policy that `aorl export` and the C API run, bit for bit.
//
// One training run:
//   collect   episode e: the integrator (gain g, from the gain search) flies the first warmup_episodes, then the
//             latest policy; both with Gaussian exploration noise of sigma = exploration * (pi/2) * RMS_integrator
//             rad per component; the rows x_t, the applied commands a_t and the observations are kept
//   target    the hindsight command: with the lag k, a*_t = a_t + (pi/2) o_{t+k} (the increment that would have
//             zeroed the residual k frames later); with a lag of k..k+J frames (loop.lag_jitter_frames = J), the
//             average over the lags a frame shows, q_j = loop::shown_lag_probabilities:
//             a*_t = sum_j q_j (pi/2) o_{t+k+j} + sum_{j,m} q_j q_m (P_{t+j-m} - P_{t-1}), P_n = a_0 + ... + a_n
//   fit       S = argmin sum over the last replay_episodes episodes of |atanh(a*_t / L) - S x_t|^2 + ridge terms
//             (each input's ridge relative to its energy), from the episodes' normal equations
//   validate  every validate_every episodes: the policy on validation episodes (seeds disjoint from the evaluation
//             seeds); the lowest RMS is the kept policy
// Episodes that run away (the environment's runaway flag) end there; their frames up to the runaway are kept.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "aorl/core/random.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/rl/evaluation.hpp"
#include "aorl/rt/features.hpp"
#include "aorl/rt/model.hpp"

namespace aorl::rl {

/// The learner's keys (`aorl train --learner hindsight-ls --ls key=value`, or a scenario's [hindsight_ls] table).
/// Every key, its unit, range and doc line is in hindsight_ls_keys(); the defaults are the fields' initialisers.
struct HindsightLsConfig {
  std::int64_t episodes = 20;             ///< Episodes to collect in total.
  std::int64_t episode_frames = 30000;    ///< Frames per training and validation episode; 0 = the scenario's.
  std::int64_t warmup_episodes = 5;       ///< Episodes flown by the integrator before the first fit.
  double exploration = 0.04;              ///< Noise sigma per command component, in units of (pi/2) RMS_integrator.
  std::int64_t replay_episodes = 10;      ///< The fit uses the last this many episodes.
  std::int64_t observation_history = 20;  ///< Past pseudo-open-loop measurements in the row (p_t .. p_{t-m+1}).
  /// Time constants of the long averages of p, frames; those longer than episode_frames / 5 are left out.
  std::vector<std::int64_t> input_memory = {10, 20, 30, 50, 70, 100, 150, 200, 300, 500, 700, 1000};
  /// Episode segments with their own linear map, frames; boundaries at or past episode_frames are left out.
  std::vector<std::int64_t> input_segments = {2000, 6000};
  double ridge = 1e-9;                   ///< Ridge of the fit, relative to each input's energy.
  double action_limit_rad = 0.0;         ///< L: commands are L tanh(S x), rad RMS; 0 = 4 x the loop's action limit.
  std::int64_t lag_frames = 0;           ///< k of the hindsight target and of p_t; 0 = the scenario's loop.lag_frames.
  std::int64_t lag_jitter_frames = -1;   ///< J; -1 = the scenario's loop.lag_jitter_frames.
  std::int64_t validate_every = 2;       ///< Validation every this many episodes after the warm-up; 0 = never.
  std::int64_t validation_episodes = 2;  ///< Validation episodes (their own seeds).
  std::int64_t seed = 1;                 ///< Seed of the episodes, the exploration noise and the validation episodes.

  /// Throws aorl::Error naming the key if a value is out of its range.
  void validate() const;
  /// Every key as "key = value" lines under [hindsight_ls] (loadable by apply_hindsight_ls_table).
  std::string to_toml() const;
};

/// One key of HindsightLsConfig: its name, unit, range and doc line.
struct HindsightLsKey {
  const char* name;
  const char* unit;
  double min;
  double max;
  const char* doc;
};

/// Every key of HindsightLsConfig, in the order of to_toml().
const std::vector<HindsightLsKey>& hindsight_ls_keys();

/// Sets `key` from its text (a TOML value: 20, 1e-9, [2000, 6000]); throws aorl::Error naming the key and value.
void set_hindsight_ls_key(HindsightLsConfig& config, const std::string& key, const std::string& value);

/// Applies the [hindsight_ls] table of `toml_text` (a scenario's extra tables; `source` names it in errors), then
/// "key=value" overrides. Returns the keys set.
std::vector<std::string> apply_hindsight_ls_table(HindsightLsConfig& config, const std::string& toml_text,
                                                  const std::string& source, const std::vector<std::string>& overrides);

/// "hindsight_ls.key = default  # doc (unit, [min, max])" per key: the key list of docs/hindsight-ls.md.
std::string describe_hindsight_ls_keys();

/// What the learner knows of the loop before it starts: its lag and the integrator's baseline.
struct LoopFacts {
  int lag_frames = 3;            ///< The scenario's loop.lag_frames.
  int lag_jitter_frames = 0;     ///< The scenario's loop.lag_jitter_frames.
  double integrator_gain = 0.3;  ///< The optimal integrator's gain (the warm-up's controller).
  double integrator_rms = 0.0;   ///< Its residual RMS, lambda/D (scales the exploration); > 0.
};

/// One episode of the training log.
struct HindsightLsEpisode {
  std::int64_t episode = 0;
  std::string collector;    ///< "integrator" or "policy".
  std::int64_t frames = 0;  ///< Frames collected (fewer than episode_frames if it ran away).
  bool runaway = false;
  double rms_lambda_d = 0.0;     ///< Residual RMS of the collected episode (with exploration).
  double fit_residual = -1.0;    ///< RMS of atanh(a*/L) - S x over the replay after this episode's fit; -1 = none.
  double validation_rms = -1.0;  ///< The fitted policy on the validation episodes; -1 = not validated.
  double wall_s = 0.0;           ///< Wall time since the start of training, s.
};

/// The learner. The environment's episode length must be the config's episode_frames (or the scenario's).
class HindsightLs {
 public:
  HindsightLs(const HindsightLsConfig& config, loop::Environment& env, const LoopFacts& loop);

  /// Runs the training until config.episodes are collected or `stop_requested` returns true (checked after each
  /// episode); `on_episode` is called with each log row. Returns whether all episodes were collected.
  bool train(const std::function<bool()>& stop_requested = {},
             const std::function<void(const HindsightLsEpisode&)>& on_episode = {});

  /// The latest fitted policy (a linear runtime model; valid once fitted()).
  const rt::Model& policy() const { return policy_; }
  /// The policy of the lowest validation RMS (valid once validated()).
  const rt::Model& kept_policy() const { return kept_; }
  bool fitted() const { return fits_ > 0; }
  bool validated() const { return kept_rms_ >= 0.0; }
  double kept_validation_rms() const { return kept_rms_; }

  /// Seeds of the validation episodes ("validation" stream) and of the evaluation episodes ("evaluation" stream):
  /// disjoint streams of the same seed.
  std::vector<std::uint64_t> validation_seeds() const;
  std::vector<std::uint64_t> evaluation_seeds(std::int64_t count) const;

  /// The features of the policy's rows.
  const rt::FeatureConfig& features() const { return features_; }
  const std::vector<HindsightLsEpisode>& log() const { return log_; }
  double sigma_rad() const { return sigma_rad_; }

  /// Residual RMS of `model` on `seeds` (no exploration), lambda/D.
  EvaluationRms evaluate(const rt::Model& model, const std::vector<std::uint64_t>& seeds);

 private:
  // One episode's normal equations: X^T X, X^T Y and |Y|^2 over its fitted frames.
  struct Normal {
    Eigen::MatrixXd gram;
    Eigen::MatrixXd cross;
    double energy = 0.0;
    double frames = 0.0;
  };
  HindsightLsEpisode collect(std::int64_t episode, bool by_integrator);
  Normal normal_equations(const std::vector<float>& rows, const std::vector<float>& observations,
                          const std::vector<float>& actions, std::int64_t frames) const;
  double fit();

  HindsightLsConfig config_;
  loop::Environment& env_;
  LoopFacts loop_;
  int lag_ = 0, jitter_ = 0;
  std::vector<double> q_;  // shown lag probabilities
  rt::FeatureConfig features_;
  RandomStreams streams_;
  double sigma_rad_ = 0.0;
  std::vector<Normal> replay_;  // newest last
  rt::Model policy_, kept_;
  std::int64_t fits_ = 0;
  double kept_rms_ = -1.0;
  std::vector<HindsightLsEpisode> log_;
};

}  // namespace aorl::rl
