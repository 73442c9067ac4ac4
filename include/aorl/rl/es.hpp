#pragma once
// Fine-tuning a trained policy without a critic: an evolution strategy on the closed-loop residual.
//
// RDPG improves the actor along the critic's action gradient, and near the physical limit that gradient is mostly
// error (benchmarks/RESULTS.md, "The critic's action gradient"). An evolution strategy (Salimans et al. 2017) needs
// no critic: each iteration draws P directions eps_i in the space of the tuned parameters theta, runs the closed loop
// with theta + sigma eps_i and theta - sigma eps_i on the same episodes (common random numbers: the pair differs only
// by its parameters), and estimates the gradient of the mean squared residual as
//   g = sum_i (J(theta + sigma eps_i) - J(theta - sigma eps_i)) eps_i / (2 P sigma J(theta)),
// J the mean |r_t|^2 over the episodes (lambda/D)^2, normalised by the iteration's mean J so that the step does not
// depend on the residual's scale; Adam takes the step. Model-free and exact in expectation for the smoothed objective;
// its cost is 2P episodes an iteration. Not in the paper.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "aorl/core/random.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/rl/policy.hpp"

namespace aorl::rl {

/// Which of the actor's parameters an evolution strategy tunes.
enum class EsLayers {
  kOutput,  ///< The output layer only (weights and bias, and the skip path's weights if the actor has one).
  kHead,    ///< The layers after the LSTM (the fully connected layer and the output layer, with the skip path).
  kAll,     ///< Every parameter, the LSTM's included.
};
std::string to_string(EsLayers layers);
/// Parses "output", "head" or "all"; anything else is an aorl::Error naming `where` and the value.
EsLayers parse_es_layers(const std::string& name, const std::string& where);

struct EsConfig {
  EsLayers layers = EsLayers::kHead;
  int pairs = 16;               ///< P, antithetic pairs of directions per iteration (2P episodes runs).
  double sigma = 1e-3;          ///< Perturbation standard deviation, in parameter units.
  double learning_rate = 1e-4;  ///< Adam's step size, in parameter units.
  int episodes = 1;             ///< Episodes per fitness; the same ones for every candidate of an iteration.
  int eval_episodes = 2;        ///< Validation episodes (fixed seeds, never trained on).
  std::uint64_t seed = 1;       ///< Directions and training episodes derive from it.

  /// Throws aorl::Error naming the first out-of-range field and its value.
  void validate() const;
};

/// One iteration's record.
struct EsIteration {
  std::int64_t iteration = 0;
  double rms = 0.0;        ///< sqrt of the mean J of the iteration's 2P candidates, lambda/D.
  double step_norm = 0.0;  ///< |theta_new - theta_old|, parameter units.
};

class EsTuner {
 public:
  /// Tunes `policy`'s actor (in place) on `env`. Both must outlive the tuner.
  EsTuner(RlPolicy& policy, loop::Environment& env, EsConfig config);

  /// Runs one iteration: 2P candidates, the gradient estimate, one Adam step; the actor then holds the new theta.
  EsIteration step();

  /// Residual RMS of the current actor over the validation episodes, lambda/D.
  double validate();

  /// The validation episodes' seeds.
  const std::vector<std::uint64_t>& validation_seeds() const { return validation_seeds_; }
  /// The number of tuned parameters.
  std::int64_t dimension() const { return theta_.numel(); }
  std::int64_t iterations() const { return iteration_; }

 private:
  void write_parameters(const torch::Tensor& theta);
  double fitness(const torch::Tensor& theta, const std::vector<std::uint64_t>& seeds);

  RlPolicy& policy_;
  loop::Environment& env_;
  EsConfig config_;
  std::vector<torch::Tensor> parameters_;  // the tuned ones, in order
  torch::Tensor theta_;                    // their values, flattened, double
  std::unique_ptr<torch::optim::Adam> optimizer_;
  RandomStreams streams_;
  Rng directions_;
  std::vector<std::uint64_t> validation_seeds_;
  std::int64_t iteration_ = 0;
};

}  // namespace aorl::rl
