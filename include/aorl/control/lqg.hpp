#pragma once
// LQG control of tip/tilt with vibration modes (Kalman filter + linear-quadratic regulator), as on SPHERE and GPI.
//
// Per axis the state is z_t = [x_t; DM_t; a_{t-1} .. a_{t-tau+1}]: the disturbance model's states x (vibration modes
// and the background AR model of control/identification.hpp, d_t = C_d x_t), the corrector position DM_t (rad RMS)
// and the commands already queued (tau - 1 of them, rad RMS). One frame:
//
//   x_{t+1} = A_d x_t + w_t              cov(w) = Q_d   (each mode and the background driven by its innovation)
//   DM_{t+1} = DM_t + a_{t+1-tau}        (the oldest queued command, or a_t itself for tau = 1)
//   y_t = C_d x_t + n_t                  the pseudo-open-loop measurement o_t + DM_t / c, var(n) = R
//   cost sum_t (C_d x_t - DM_t / c)^2 + rho a_t^2   (the residual in lambda/D, rho the command penalty)
//
// The Kalman filter runs on x alone (DM and the queue are known exactly from the applied commands), in its steady
// state: prior covariance P from the filter Riccati equation, gain L = P C_d^T (C_d P C_d^T + R)^-1, estimate
// x^_{t|t} = x^_{t|t-1} + L (y_t - C_d x^_{t|t-1}), x^_{t+1|t} = A_d x^_{t|t}. The regulator a_t = -K z^_{t|t} comes
// from the control Riccati equation on the whole state; as rho -> 0 it tends to the certainty-equivalent predictor
// a_t = c C_d A_d^tau x^_{t|t} - DM_t - (a_{t-tau+1} + .. + a_{t-1}), which puts the corrector at the disturbance
// predicted for the frame the command lands. Both Riccati equations are solved by the structure-preserving doubling
// algorithm, which converges quadratically even for the lightly damped modes of vibrations.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "aorl/config/scenario.hpp"
#include "aorl/control/controller.hpp"
#include "aorl/control/identification.hpp"

namespace aorl::control {

/// The stabilising solution X of the discrete algebraic Riccati equation
///   X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q
/// (A n x n, B n x m, Q n x n symmetric >= 0, R m x m symmetric > 0), by the structure-preserving doubling algorithm.
/// Throws aorl::Error on inconsistent sizes, or if it does not converge (relative change > 1e-12 after 100 doublings:
/// (A, B) not stabilisable or an unstable mode hidden from Q).
Eigen::MatrixXd solve_dare(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& b,
                           const Eigen::Ref<const Eigen::MatrixXd>& q, const Eigen::Ref<const Eigen::MatrixXd>& r);

/// A steady-state Kalman filter for x_{t+1} = A x_t + w, y_t = C x_t + n (cov(w) = Q, cov(n) = R).
struct KalmanDesign {
  Eigen::MatrixXd prior_covariance;  ///< P = cov(x_t - x^_{t|t-1}), from the dual Riccati equation.
  Eigen::MatrixXd gain;              ///< L = P C^T (C P C^T + R)^-1 (the measurement-update gain).
};
KalmanDesign steady_state_kalman(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& c,
                                 const Eigen::Ref<const Eigen::MatrixXd>& q,
                                 const Eigen::Ref<const Eigen::MatrixXd>& r);

/// LQG settings.
struct LqgOptions {
  /// rho, the penalty on the command (lambda/D)^2 per (rad RMS)^2; small: the regulator is then the certainty-
  /// equivalent predictor. It must be positive for the Riccati equation.
  double command_penalty = 1e-8;
};

/// The design of one axis (all matrices in the state layout above).
struct LqgAxisDesign {
  Eigen::MatrixXd a_d, c_d, q_d;  ///< Disturbance model: A_d, C_d (1 x n_d), Q_d.
  double r = 0.0;                 ///< Measurement noise variance R, (lambda/D)^2.
  KalmanDesign kalman;            ///< On the disturbance states.
  Eigen::MatrixXd a, b, cost;     ///< Whole-state A, B and the residual row M (cost = M^T M + ...).
  Eigen::MatrixXd riccati;        ///< Control Riccati solution X.
  Eigen::RowVectorXd feedback;    ///< K: a_t = -K z^_{t|t}.
};

/// Builds one axis' design from its identified model, for a loop of `lag_frames` at `rate_hz`.
LqgAxisDesign design_lqg_axis(const AxisDisturbanceModel& model, double rate_hz, int lag_frames,
                              const LqgOptions& options = {});

/// The LQG controller: one independent design per axis.
class Lqg final : public Controller {
 public:
  /// Throws aorl::Error if the model has no axes or a Riccati equation has no solution.
  Lqg(const DisturbanceModel& model, int lag_frames, const LqgOptions& options = {});

  std::string name() const override { return "lqg"; }
  void reset() override;
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override;

  const std::vector<LqgAxisDesign>& designs() const { return designs_; }

 private:
  struct AxisState {
    Eigen::VectorXd prior;      // x^_{t|t-1}
    Eigen::VectorXd posterior;  // x^_{t|t}
    Eigen::VectorXd known;      // [DM_t; a_{t-1} .. a_{t-tau+1}], rad RMS
  };
  std::vector<LqgAxisDesign> designs_;
  std::vector<AxisState> state_;
  int lag_;
};

/// Fits the LQG controller of `scenario`: an identification run of `seconds` on `seed` with an integrator of loop gain
/// `gain` (0: default_identification_gain), its pseudo-open loop identified with `identification`.
Lqg fit_lqg(const config::Scenario& scenario, double seconds, std::uint64_t seed, double gain = 0.0,
            const IdentificationOptions& identification = {}, const LqgOptions& options = {});

}  // namespace aorl::control
