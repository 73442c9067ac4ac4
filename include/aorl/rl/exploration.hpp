#pragma once
// Exploration noise of the paper (eq. 10): a_t = pi(s_t) + N(0, sigma_k), sigma_k = sigma_0 / (1 + zeta k) for
// episode k (k = 0 for the first episode). Header-only; draws from its own random stream.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "aorl/core/random.hpp"

namespace aorl::rl {

/// The decaying standard deviation of the Gaussian exploration noise.
struct ExplorationSchedule {
  double sigma0_rad = 0.3;  ///< sigma_0, rad RMS (paper: 0.3).
  double decay = 0.005;     ///< zeta, per episode (paper: 0.005).

  /// sigma_k for episode k (0-based), rad RMS.
  double sigma(std::int64_t episode) const { return sigma0_rad / (1.0 + decay * static_cast<double>(episode)); }
};

/// Independent Gaussian noise on each action component.
class GaussianNoise {
 public:
  explicit GaussianNoise(Rng rng) : rng_(std::move(rng)) {}

  /// Adds N(0, sigma) to each component of `action` (sigma in action units); sigma <= 0 adds nothing and draws
  /// nothing.
  void add(Eigen::Ref<Eigen::VectorXd> action, double sigma) {
    if (!(sigma > 0.0)) return;
    for (Eigen::Index i = 0; i < action.size(); ++i) action[i] += sigma * standard_normal(rng_);
  }

  Rng& rng() { return rng_; }
  const Rng& rng() const { return rng_; }

 private:
  Rng rng_;
};

}  // namespace aorl::rl
