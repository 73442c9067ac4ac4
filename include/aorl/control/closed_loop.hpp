#pragma once
// Running a controller in closed loop on an environment and recording its telemetry.

#include <cstdint>
#include <functional>

#include <Eigen/Core>

#include "aorl/control/controller.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::control {

/// Frame-by-frame record of a closed-loop run; row t is frame t, columns are axes.
struct Telemetry {
  double rate_hz = 0.0;
  Eigen::MatrixXd disturbance;   ///< d_t, lambda/D.
  Eigen::MatrixXd residual;      ///< r_t = d_t - DM_t, lambda/D (true, noise-free).
  Eigen::MatrixXd observation;   ///< o_t seen by the controller, lambda/D.
  Eigen::MatrixXd command;       ///< a_t computed at frame t, after clipping, action units (rad RMS).
  Eigen::MatrixXd correction;    ///< DM_t, action units (rad RMS).
  Eigen::VectorXd reward;        ///< r_t.
  std::size_t runaway_frames = 0;  ///< Frames flagged as runaway (stroke limit hit or residual out of range).

  std::size_t frames() const { return static_cast<std::size_t>(residual.rows()); }
};

/// Resets `env` with `seed` and `controller`, then runs `frames` frames (one episode of the environment, or several
/// if frames exceeds it: the environment and controller are reset at each episode start with seed + episode).
/// `progress`, if given, is called with the number of frames done, every few thousand frames.
Telemetry run_closed_loop(loop::Environment& env, Controller& controller, std::uint64_t seed, std::size_t frames,
                          const std::function<void(std::size_t)>& progress = {});

}  // namespace aorl::control
