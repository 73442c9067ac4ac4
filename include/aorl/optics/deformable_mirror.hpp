#pragma once
// A deformable mirror with Gaussian influence functions (hcipy's make_gaussian_influence_functions and
// DeformableMirror): k x k actuators on a square grid of pitch p, actuator (ix, iy) at ((ix - (k-1)/2) p,
// (iy - (k-1)/2) p), index iy * k + ix. Influence f(r) = exp(-r^2 / (2 sigma^2)) - exp(-(c p)^2 / (2 sigma^2)) for
// r <= c p and 0 beyond, sigma = p / sqrt(-2 ln crosstalk) (the value at the nearest neighbour is the crosstalk).
// The surface is in metres; the phase it adds on reflection is 4 pi surface / lambda.
//
// Not modelled: actuator hysteresis and creep, a non-linear response, dead actuators.

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace aorl::optics {

struct DeformableMirrorParams {
  int actuators_across = 17;        ///< k, actuators along each axis.
  double pitch_m = 0.5;             ///< Actuator pitch p in the pupil, m.
  double crosstalk = 0.15;          ///< Influence at the nearest neighbour, in (0, 1).
  double cutoff = 3.0;              ///< Influence cut to zero beyond this many pitches.
};

class DeformableMirror {
 public:
  /// The mirror on the N x N pupil grid of diameter D (optics::pupil_axis). Throws aorl::Error for k < 1, p <= 0,
  /// crosstalk outside (0, 1) or cutoff <= 0.
  DeformableMirror(const DeformableMirrorParams& params, int samples, double diameter_m);

  const DeformableMirrorParams& params() const { return params_; }
  int actuators() const { return params_.actuators_across * params_.actuators_across; }
  /// Gaussian width sigma, m.
  double sigma_m() const { return sigma_m_; }
  /// Actuator positions along one axis, m.
  const Eigen::VectorXd& actuator_axis_m() const { return actuator_axis_; }

  /// The exact influence functions (hcipy's, offset and cut-off included): N^2 x k^2, pixel index iy * N + ix.
  const Eigen::SparseMatrix<double>& influence_functions() const { return influence_; }

  /// Surface (m) of actuator commands (m), exact: influence_functions() * commands.
  void surface_exact(const Eigen::Ref<const Eigen::VectorXd>& commands_m, Eigen::Ref<Eigen::VectorXd> out) const;

  /// Surface (m) by the separable Gaussian G_y A G_x^T, which leaves out the offset and the cut-off: it differs
  /// from the exact surface by at most exp(-(c p)^2 / (2 sigma^2)) sum |a| (3.8e-8 of the stroke per actuator for
  /// the defaults). Does not allocate.
  void surface(const Eigen::Ref<const Eigen::VectorXd>& commands_m, Eigen::Ref<Eigen::VectorXd> out);

 private:
  DeformableMirrorParams params_;
  int samples_;
  double sigma_m_;
  Eigen::VectorXd actuator_axis_;
  Eigen::SparseMatrix<double> influence_;
  Eigen::MatrixXd gx_;    // N x k: exp(-(x_i - a_j)^2 / (2 sigma^2))
  Eigen::MatrixXd work_;  // k x N
};

}  // namespace aorl::optics
