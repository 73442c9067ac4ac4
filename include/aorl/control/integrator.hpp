#pragma once
// The integrator, the baseline every AO system runs, and the search for its optimal gain.
//
// Sign convention: the residual is disturbance minus correction and the corrector integrates the commands, so a
// positive gain corrects: a_t = g * c * o_t - leak * u_{t-1}, with c = pi/2 rad RMS per lambda/D (so that g is the
// dimensionless loop gain: a command moves the PSF by g o_t lambda/D) and u_{t-1} = sum of the previous commands (the
// integrator's own estimate of the corrector position). leak = 0 is the pure integrator.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "aorl/config/scenario.hpp"
#include "aorl/control/controller.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::control {

class Integrator final : public Controller {
 public:
  /// `gain`: dimensionless loop gain g; `leak`: fraction of the integrated command forgotten per frame (0..1).
  explicit Integrator(double gain, double leak = 0.0, std::size_t action_size = 2);

  std::string name() const override { return leak_ > 0.0 ? "leaky-integrator" : "integrator"; }
  void reset() override;
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override;

  double gain() const { return gain_; }
  double leak() const { return leak_; }
  std::size_t action_size() const { return static_cast<std::size_t>(integrated_.size()); }

 private:
  double gain_;
  double leak_;
  Eigen::VectorXd integrated_;  // u_{t-1}, action units
};

/// A controller that never moves the corrector (open loop).
class OpenLoop final : public Controller {
 public:
  std::string name() const override { return "none"; }
  void reset() override {}
  void act(const Eigen::Ref<const Eigen::VectorXd>&, const Eigen::Ref<const Eigen::VectorXd>&,
           Eigen::Ref<Eigen::VectorXd> action) override {
    action.setZero();
  }
};

/// The result of an optimal-gain search.
struct GainSearch {
  double gain = 0.0;             ///< The gain with the lowest RMS.
  double rms = 0.0;              ///< Its residual RMS sqrt(<x^2 + y^2>), lambda/D.
  std::vector<double> gains;     ///< Every gain tried, ascending.
  std::vector<double> rms_values;///< RMS for each gain tried, lambda/D.
};

/// Finds the integrator gain with the lowest residual RMS over `seconds` of closed loop (one episode of that length),
/// every gain on the same disturbance realization (`seed`). A coarse scan (step 0.02) over (0, limit) with limit the
/// stability limit of the lag, then a fine scan (step 0.001) +-0.02 around the best coarse gain: the optimum is found
/// to +-0.0005.
GainSearch tune_integrator(const config::Scenario& scenario, double seconds, std::uint64_t seed);

/// Integrator gain search on any environment, a bench included (tune_integrator above makes a TipTiltEnvironment of
/// its own): gains from `step` to `max_gain` in steps of `step`, then +-step around the best in steps of step / 5,
/// each a closed-loop run of `frames` frames with seed `seed`; the RMS is that of the observations (what a bench measures).
/// `on_run`, if given, is called after each run with its number (1-based), the number of runs, the gain and its RMS
/// (on a bench each run takes frames / rate seconds: the search is minutes). `done` holds runs of an interrupted
/// search with the same arguments (its gains and rms_values): their gains are not run again, their RMS is taken as
/// measured, and `on_run` is called only for the runs made now (numbered after those reused).
GainSearch tune_integrator_on(
    loop::Environment& env, std::size_t frames, std::uint64_t seed, const GainSearch& done = {},
    const std::function<void(std::size_t run, std::size_t runs, double gain, double rms)>& on_run = {},
    double max_gain = 1.0, double step = 0.05);

}  // namespace aorl::control
