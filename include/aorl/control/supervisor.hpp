#pragma once
// A supervisor that hands the loop to a fallback controller (the integrator) while the residual is out of range, the
// guard a learned controller needs on a bench: a policy is only trained on the residuals its own loop produces, and
// far outside them (the corrector reset at the start of an episode, a bump of the bench) it may push the wrong way.
//
// Every frame both controllers see the observation and the command that was actually applied, so the primary's
// memory (an LSTM state) follows the real history while the fallback drives, and either can take over at once. The
// fallback takes over at the first frame where some |o_j| > observation_limit and hands back after recover_frames
// consecutive frames with every |o_j| <= observation_limit.

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "aorl/control/controller.hpp"

namespace aorl::control {

struct SupervisorConfig {
  double observation_limit = 0.0;  ///< Take over while any |o_j| exceeds this, observation units (lambda/D); > 0.
  std::size_t recover_frames = 10; ///< In-range frames before the primary gets the loop back; >= 1.
};

/// The supervisor's decision alone, for loops that are not a Controller (the RL data collection): update() once per
/// frame says whether the fallback drives this frame.
class RangeGuard {
 public:
  /// Throws aorl::Error on a bad configuration.
  explicit RangeGuard(const SupervisorConfig& config);
  /// Takes the observation of this frame; returns true while the fallback has the loop.
  bool update(const Eigen::Ref<const Eigen::VectorXd>& observation);
  /// Gives the loop to the primary.
  void reset();
  bool engaged() const { return engaged_; }
  const SupervisorConfig& config() const { return config_; }

 private:
  SupervisorConfig config_;
  bool engaged_ = false;
  std::size_t calm_frames_ = 0;  // consecutive in-range frames while engaged
};

/// Counts since construction (reset() keeps them).
struct SupervisorCounters {
  std::uint64_t frames = 0;          ///< act() calls.
  std::uint64_t fallback_frames = 0; ///< Frames whose command came from the fallback.
  std::uint64_t takeovers = 0;       ///< Times the fallback took the loop.
};

class Supervisor final : public Controller {
 public:
  /// Both controllers must outlive the supervisor. Throws aorl::Error on a bad configuration.
  Supervisor(Controller& primary, Controller& fallback, const SupervisorConfig& config, std::size_t action_size = 2);

  std::string name() const override { return primary_.name() + "+supervisor"; }
  /// Resets both controllers and gives the loop to the primary.
  void reset() override;
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override;

  /// True while the fallback has the loop (after the last act()).
  bool engaged() const { return guard_.engaged(); }
  const SupervisorCounters& counters() const { return counters_; }
  const SupervisorConfig& config() const { return guard_.config(); }

 private:
  Controller& primary_;
  Controller& fallback_;
  RangeGuard guard_;
  Eigen::VectorXd primary_action_, fallback_action_;
  SupervisorCounters counters_;
};

}  // namespace aorl::control
