#pragma once
// Modal control of the high-order loop: a modal reconstructor from the interaction matrix (its singular modes, the
// weakest filtered out), the modal integrator with one gain or a gain per mode, the per-mode gains that minimise
// each mode's residual on a recorded pseudo-open-loop series, and a linear predictive controller per mode
// (control::fit_predictor on each mode's pseudo-open-loop coefficients).
//
// Sign convention (loop::HighOrderEnvironment): o = D (x - DM) for a turbulence x in actuator space, so R o
// estimates x - DM and a positive gain corrects: a_t = V g (R o_t), R = S^-1 U^T, D = U S V^T.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "aorl/control/controller.hpp"
#include "aorl/control/predictive.hpp"

namespace aorl::loop {
class Environment;
}

namespace aorl::control {

/// Slaving of the actuators the sensor barely sees, on a k x k grid (index iy * k + ix): actuator j is slaved when its
/// column of the interaction matrix D has a norm below `fraction` x the largest column's; a slaved actuator moves as
/// the mean of its controlled neighbours (the 8 around it), or stays at rest when none is controlled. Returns S
/// (actuators x controlled actuators, a = S u). fraction = 0 slaves none (S = identity). Throws aorl::Error when D
/// does not have k^2 columns or fraction is outside [0, 1).
Eigen::MatrixXd slaving_matrix(const Eigen::MatrixXd& interaction, int actuators_across, double fraction);

/// The singular modes of an interaction matrix D (slopes x actuators), those below threshold x the largest singular
/// value filtered out. With a slaving matrix S the modes are those of D restricted to the mirror shapes S allows:
/// D Q = U S W^T with Q an orthonormal basis of the range of S, and V = Q W (still orthonormal columns).
class ModalBasis {
 public:
  /// Throws aorl::Error for an empty matrix, a threshold outside [0, 1) or a slaving matrix of another size (an
  /// empty one slaves nothing).
  ModalBasis(const Eigen::MatrixXd& interaction, double threshold, const Eigen::MatrixXd& slaving = {});

  int modes() const { return static_cast<int>(singular_values_.size()); }
  int slopes() const { return static_cast<int>(reconstructor_.cols()); }
  int actuators() const { return static_cast<int>(v_.rows()); }
  /// The kept singular values, descending.
  const Eigen::VectorXd& singular_values() const { return singular_values_; }
  /// Modal coefficients of slopes, c = S^-1 U^T o (actuator units). Does not allocate.
  void coefficients(const Eigen::Ref<const Eigen::VectorXd>& slopes, Eigen::Ref<Eigen::VectorXd> c) const;
  /// Actuator commands of modal coefficients, a = V c. Does not allocate.
  void commands(const Eigen::Ref<const Eigen::VectorXd>& c, Eigen::Ref<Eigen::VectorXd> a) const;
  /// Modal coefficients of actuator commands, c = V^T a (V has orthonormal columns). Does not allocate.
  void project(const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> c) const;

 private:
  Eigen::VectorXd singular_values_;
  Eigen::MatrixXd reconstructor_;  // modes x slopes: S^-1 U^T
  Eigen::MatrixXd v_;              // actuators x modes
};

/// The modal integrator a_t = V (g o (R o_t)) - leak u_{t-1}, g one gain per mode, u_{t-1} the sum of the previous
/// commands (the integrator's estimate of the mirror). A small leak bleeds off what the sensor does not see (the
/// actuators outside the valid lenslets, which otherwise drift).
class ModalIntegrator final : public Controller {
 public:
  /// `gains`: one per mode of `basis`, or a single gain for all; `leak` in [0, 1). Throws aorl::Error otherwise.
  ModalIntegrator(ModalBasis basis, const Eigen::VectorXd& gains, double leak = 0.0);
  /// A leak per mode (`leaks`, one per mode, each in [0, 1)): u_{t-1}'s modal coefficients bleed off at their own
  /// rates, the part of u_{t-1} outside the modes (the action limit's clipping) at the largest of them.
  ModalIntegrator(ModalBasis basis, const Eigen::VectorXd& gains, const Eigen::VectorXd& leaks);

  std::string name() const override { return uniform_ ? "integrator" : "modal-integrator"; }
  void reset() override { integrated_.setZero(); }
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override;

  const ModalBasis& basis() const { return basis_; }
  const Eigen::VectorXd& gains() const { return gains_; }
  /// The leak of each mode.
  const Eigen::VectorXd& leaks() const { return leaks_; }

 private:
  ModalBasis basis_;
  Eigen::VectorXd gains_, leaks_;
  bool uniform_;
  double leak_;  // a single leak for all modes, or the largest of the modes' (outside the modes)
  bool modal_leak_ = false;
  Eigen::VectorXd c_, integrated_, leaked_, held_;
};

/// Pseudo-open-loop modal coefficients p_t = R o_t + P DM_t (rows = frames, columns = modes), recorded on
/// `frames` frames of closed loop with `controller` from `seed` (P = V^T: the mirror's position in the modes; the
/// observation is the noisy one, as an instrument measures it).
Eigen::MatrixXd record_pseudo_open_loop(loop::Environment& env, Controller& controller, const ModalBasis& basis,
                                        std::uint64_t seed, std::size_t frames);

/// Per-mode integrator gains: for each mode, the gain in (0, max_gain] (steps of 0.01) with the lowest mean square
/// residual when the integrator DM_t = DM_{t-1} + g (p_{t-lag} - DM_{t-lag}) runs on that mode's pseudo-open-loop
/// series p (a column of `pol`). Noise in p is measured noise: it enters as it does in the loop.
Eigen::VectorXd optimal_modal_gains(const Eigen::MatrixXd& pol, int lag_frames, double max_gain = 1.0);

/// A linear predictor per mode, p^_{t+lag} from the last n pseudo-open-loop coefficients, and the command that puts
/// the mirror there when it arrives: a_t = V (p^_{t+lag} - DM_t - queued commands), in the modal space; the
/// controller tracks the mirror from its own applied commands (the previous action handed to act()).
class ModalPredictiveController final : public Controller {
 public:
  /// `predictors`: one per mode of `basis`, each with horizon lag_frames and no averages. Throws aorl::Error
  /// otherwise.
  ModalPredictiveController(ModalBasis basis, std::vector<LinearPredictor> predictors, int lag_frames);

  std::string name() const override { return "predictive"; }
  void reset() override;
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override;

 private:
  ModalBasis basis_;
  std::vector<LinearPredictor> predictors_;
  int lag_;
  int history_;
  Eigen::MatrixXd pol_;       // modes x history: ring of past pseudo-open-loop coefficients
  Eigen::MatrixXd queued_;    // modes x lag: ring of the last lag commands (modal)
  Eigen::VectorXd position_;  // the mirror, modal
  Eigen::VectorXd c_, previous_, command_;
  std::int64_t frame_ = 0;
};

/// Fits one predictor per mode on a pseudo-open-loop record (record_pseudo_open_loop), horizon = lag.
std::vector<LinearPredictor> fit_modal_predictors(const Eigen::MatrixXd& pol, int lag_frames, int history_frames,
                                                  double regularization = 1e-6);

}  // namespace aorl::control
