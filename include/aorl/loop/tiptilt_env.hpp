#pragma once
// The paper's closed tip/tilt loop (section 3): disturbance -> residual -> focal image -> centre of gravity, with a
// corrector that integrates incremental commands after a servo lag. See docs/loop.md for the timing diagram.

#include <cstdint>
#include <memory>
#include <vector>

#include "aorl/config/scenario.hpp"
#include "aorl/core/random.hpp"
#include "aorl/disturbance/source.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/optics/tiptilt_imager.hpp"

namespace aorl::loop {

/// Builds the summed disturbance of a scenario (sources in a fixed order: vibrations, power law, varying vibration,
/// replay), each later drawing from its own stream.
disturbance::Sum make_disturbance(const config::DisturbanceParams& params);

/// Tip/tilt closed loop: 2 observations (COG x, y in lambda/D) and 2 actions (incremental tip/tilt, rad RMS).
///
/// Frame t (tau = lag_frames, c = pi/2 rad per lambda/D):
///   DM_t = clip(DM_{t-1} + a_{t-tau}, +-stroke)   a_k = 0 for k < 0
///   r_t  = d_t - DM_t / c                          (lambda/D)
///   o_t  = COG(image(r_t)) + n_t                   (or r_t + n_t for the linear sensor)
///   reward r_t = -|o_t|^2 / b^2
/// reset(seed) returns o_0 with DM_0 = 0; step(a_t) queues a_t (clipped to +-action_limit) and returns frame t+1.
///
/// With loop.lag_jitter_frames = J > 0 the commanded positions P_k = clip(P_{k-1} + a_k, +-stroke) each get their own
/// lag d_k = tau + U{0..J}, and DM_t = P_k of the newest k with k + d_k <= t: a command overtaken by a newer one is
/// never shown. This is the bench emulator's delay (lab::BenchPhysics with delay tau..tau + J), drawn from the same
/// "bench_delay" stream, so one seed gives both the same delays. J = 0 is the fixed lag. With
/// loop.lag_jitter_dwell_frames = M > 1 a drawn lag holds for M commands on average (VaryingDelay), as the emulator's
/// bench.delay.dwell_frames.
class TipTiltEnvironment final : public Environment {
 public:
  explicit TipTiltEnvironment(const config::Scenario& scenario);

  std::size_t observation_size() const override { return 2; }
  std::size_t action_size() const override { return 2; }
  double action_limit() const override { return scenario_.loop.action_limit_rad; }
  std::size_t episode_length() const override { return static_cast<std::size_t>(scenario_.loop.episode_length); }
  double rate_hz() const override { return scenario_.loop.rate_hz; }

  const Eigen::VectorXd& reset(std::uint64_t seed) override;
  const Step& step(const Eigen::Ref<const Eigen::VectorXd>& action) override;

  const config::Scenario& scenario() const { return scenario_; }

  /// The frame index within the episode (0 after reset).
  std::size_t frame() const { return frame_; }

  const Step& current() const override { return step_; }

 private:
  void sense();  // fills step_.residual, observation, reward, runaway from disturbance and correction

  config::Scenario scenario_;
  std::unique_ptr<optics::TipTiltImager> imager_;  // null for the linear sensor
  disturbance::Sum disturbance_;
  Rng noise_rng_;
  VaryingDelay delay_;  // d_k in [tau, tau + J] (used when J > 0)
  // Rings over the last tau + J + 1 frames k (column k mod size): commanded position P_k, its lag d_k, and whether
  // the stroke limit clipped it.
  Eigen::MatrixXd positions_;
  std::vector<int> lags_;
  std::vector<bool> clipped_;
  std::int64_t shown_ = -1;  // k of the position on the corrector (-1: none yet, DM = 0)
  std::size_t frame_ = 0;
  Step step_;
  Eigen::VectorXd reset_observation_;
};

}  // namespace aorl::loop
