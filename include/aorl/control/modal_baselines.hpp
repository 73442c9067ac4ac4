#pragma once
// The high-order loop's baseline controllers, built the same way for `aorl simulate`, `aorl compare` and the
// baselines benchmark: open loop, the modal integrator with one gain, the modal integrator with per-mode gains fitted
// on a recorded pseudo-open loop, and the per-mode linear predictive controller fitted on the same record. The record
// is the single-gain integrator's, on its own seed (not the evaluation's), made once on first use.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "aorl/control/controller.hpp"
#include "aorl/control/modal.hpp"

namespace aorl::loop {
class HighOrderEnvironment;
}

namespace aorl::control {

/// The baselines' settings (benchmarks/RESULTS.md, "High-order loop", says why each has its value).
struct ModalBaselineOptions {
  double threshold = 0.05;        ///< Modal filtering: singular values below this x the largest are dropped.
  double gain = 0.3;              ///< The single-gain integrator's gain.
  double leak = 0.01;             ///< Both integrators' leak on the well-seen modes.
  /// Modes whose singular value is below weak_mode x the largest (those of the actuators on the pupil's rim and
  /// beyond, which the partly lit edge lenslets see weakly) leak at weak_leak: without it they drift until the edge
  /// lenslets' spots pass half the detector window (+-2 lambda/d), where the slopes wrap and a 4 lambda/d shift reads
  /// zero, and the loop locks there (seed 1: 526 nm over 10 s with 0.01 for every mode, 193 nm over 5 s and 260 nm
  /// over 20 s with this; benchmarks/RESULTS.md, "High-order loop").
  double weak_mode = 0.3;
  double weak_leak = 0.05;        ///< The leak of those modes.
  double slave_below = 0.0;       ///< Actuators seen below this x the best seen are slaved (control::slaving_matrix).
  double max_modal_gain = 0.5;    ///< Cap of the per-mode gains: the scalar fit ignores the modes' coupling.
  double ridge = 1e-2;            ///< The predictors' ridge; at 1e-6 they extrapolate and the loop diverges.
  int history_frames = 4;         ///< Past values per predictor.
  std::size_t fit_frames = 4000;  ///< Frames of the integrator's pseudo-open loop the fits are made on.
  std::uint64_t fit_seed = 7;     ///< Seed of that record.
};

/// The names make() takes, in the order `aorl compare` runs them.
inline const std::vector<std::string> kModalBaselineNames{"none", "integrator", "modal-gains", "predictive"};

/// The baselines of one high-order environment: its modal basis, and the pseudo-open-loop record of the fits.
class ModalBaselines {
 public:
  /// Throws aorl::Error for options out of their domain (naming the field).
  ModalBaselines(loop::HighOrderEnvironment& env, const ModalBaselineOptions& options);

  const ModalBaselineOptions& options() const { return options_; }
  const ModalBasis& basis() const { return basis_; }

  /// The controller `name` (one of kModalBaselineNames). modal-gains and predictive record the pseudo-open loop
  /// first if it is not recorded yet (fit_frames frames of the environment from fit_seed). Throws aorl::Error naming
  /// the baselines for another name.
  std::unique_ptr<Controller> make(const std::string& name);

  /// The integrators' leak of each mode (leak, or weak_leak for the weak modes).
  Eigen::VectorXd leaks() const;

  /// The per-mode gains of the last modal-gains controller made (empty before).
  const Eigen::VectorXd& modal_gains() const { return modal_gains_; }

 private:
  const Eigen::MatrixXd& pseudo_open_loop();

  loop::HighOrderEnvironment& env_;
  ModalBaselineOptions options_;
  ModalBasis basis_;
  Eigen::MatrixXd pol_;  // frames x modes, empty until recorded
  Eigen::VectorXd modal_gains_;
};

}  // namespace aorl::control
