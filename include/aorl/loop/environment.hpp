#pragma once
// The environment contract shared by every controller and by the RL agent.
//
// One frame, in order (tau = lag_frames):
//   disturbance d_t -> residual r_t = d_t - DM_t -> observation o_t = sensor(r_t) + noise -> controller(o_t, a_{t-1})
//   -> a_t, which reaches the corrector tau frames later: DM_t = DM_{t-1} + a_{t-tau}.
// reset(seed) returns o_0 (DM_0 = 0); step(a_t) advances to frame t+1 and returns o_{t+1} with its reward r_{t+1}.
// Observation and action sizes come from the environment; nothing outside a concrete environment assumes them.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

namespace aorl::loop {

/// What one step returns; all vectors are sized once by the environment and then reused (no allocation per step).
struct Step {
  Eigen::VectorXd observation;   ///< o_{t+1}: what the controller sees (e.g. COG in lambda/D, with sensor noise).
  double reward = 0.0;           ///< r_{t+1}.
  bool done = false;             ///< The episode ended with this step.
  bool runaway = false;          ///< The corrector hit its stroke limit or the residual left the sensor's range.
  Eigen::VectorXd residual;      ///< True residual r_{t+1} = d - DM (lambda/D), for analysis only.
  Eigen::VectorXd disturbance;   ///< d_{t+1} (lambda/D).
  Eigen::VectorXd correction;    ///< DM_{t+1}, corrector position (action units, e.g. rad RMS).
  Eigen::VectorXd applied;       ///< The action actually queued after clipping (action units).
};

/// A closed-loop AO environment.
class Environment {
 public:
  virtual ~Environment() = default;

  virtual std::size_t observation_size() const = 0;
  virtual std::size_t action_size() const = 0;

  /// Largest magnitude of one action component (actions are clipped to +-this), action units.
  virtual double action_limit() const = 0;

  /// Frames per episode.
  virtual std::size_t episode_length() const = 0;

  /// Loop rate, Hz.
  virtual double rate_hz() const = 0;

  /// Starts an episode whose randomness derives from `seed`; resets disturbance and corrector; returns o_0.
  virtual const Eigen::VectorXd& reset(std::uint64_t seed) = 0;

  /// Applies action a_t (action units) and advances one frame. Does not allocate or throw.
  virtual const Step& step(const Eigen::Ref<const Eigen::VectorXd>& action) = 0;

  /// The current frame: after reset() frame 0 (with `applied` zero), after step() the frame it produced.
  virtual const Step& current() const = 0;
};

}  // namespace aorl::loop
