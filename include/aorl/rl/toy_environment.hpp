#pragma once
// A small, fast tip/tilt environment for testing and tuning the RL learner: sinusoidal vibrations, a corrector with
// servo lag and a linear sensor. It follows the loop contract of aorl::loop::Environment exactly:
//   DM_t = DM_{t-1} + a_{t-tau}            (rad RMS, a_k = 0 for k < 0)
//   r_t  = d_t - DM_t / (pi/2)             (lambda/D)
//   o_t  = clip(r_t, +-sensor_range) + n_t (lambda/D; no clip when sensor_range is 0)
//   reward r_t = -|o_t|^2 / b^2
// What it does not model: optics (no focal image, no centre-of-gravity non-linearity), power-law turbulence,
// stroke limits of the corrector. It does not depend on LibTorch.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "aorl/core/random.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::rl {

/// One sinusoid amplitude * sin(2 pi f t + phase) on one axis.
struct ToyVibration {
  int axis = 0;                     ///< Axis index (0 = x).
  double frequency_hz = 10.0;       ///< f, Hz.
  double amplitude_lambda_d = 0.5;  ///< Peak amplitude, lambda/D.
};

/// Parameters of the toy environment (defaults: lag 1, one 10 Hz vibration on x, 1 kHz).
struct ToyEnvironmentParams {
  int axes = 2;                     ///< Observation and action components.
  int lag_frames = 1;               ///< Servo lag tau, frames (>= 1).
  double rate_hz = 1000.0;          ///< Loop rate, Hz.
  int episode_length = 500;         ///< Frames per episode.
  double action_limit_rad = 1.0;    ///< Actions are clipped to +-this, rad RMS.
  std::vector<ToyVibration> vibrations = std::vector<ToyVibration>(1);  ///< The disturbance (one default one).
  bool random_phase = true;         ///< Each vibration's phase is uniform in [0, 2 pi) per episode (else 0).
  double noise_rms_lambda_d = 0.0;  ///< Gaussian sensor noise per component, lambda/D.
  double sensor_range_lambda_d = 0.0;  ///< The observation saturates at +-this, lambda/D; 0 = linear everywhere.
  double reward_scale_lambda_d = 4.0;  ///< b of the reward, lambda/D (paper: 4).
  double runaway_lambda_d = 0.0;    ///< |residual| beyond this on any axis is reported as runaway; 0 = never.
};

class ToyEnvironment final : public loop::Environment {
 public:
  /// Throws aorl::Error on invalid parameters.
  explicit ToyEnvironment(const ToyEnvironmentParams& params);

  std::size_t observation_size() const override { return static_cast<std::size_t>(params_.axes); }
  std::size_t action_size() const override { return static_cast<std::size_t>(params_.axes); }
  double action_limit() const override { return params_.action_limit_rad; }
  std::size_t episode_length() const override { return static_cast<std::size_t>(params_.episode_length); }
  double rate_hz() const override { return params_.rate_hz; }

  const Eigen::VectorXd& reset(std::uint64_t seed) override;
  const loop::Step& step(const Eigen::Ref<const Eigen::VectorXd>& action) override;
  const loop::Step& current() const override { return step_; }

  const ToyEnvironmentParams& params() const { return params_; }

 private:
  void sense();  // disturbance, residual, observation, reward and runaway at frame_

  ToyEnvironmentParams params_;
  Rng rng_;
  std::vector<double> phase_rad_;
  Eigen::MatrixXd pending_;  // lag_frames columns: pending_(:, k % lag) holds a_k until it is applied
  std::size_t frame_ = 0;
  loop::Step step_;
};

}  // namespace aorl::rl
