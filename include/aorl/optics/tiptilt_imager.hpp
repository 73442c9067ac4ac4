#pragma once
// Fraunhofer imaging of a tip/tilted circular pupil onto a focal grid, and the centre of gravity of the image.
//
// Conventions are hcipy v0.7.0's (see ../shared/reference/hcipy/meta.json and docs/optics.md):
// - pupil grid: N x N pixels of D/N, x_i = (i - (N-1)/2) D/N (no pixel at 0 for even N); aperture = 1 where
//   x^2 + y^2 <= (D/2)^2 at pixel centres, else 0;
// - focal grid: n = 2 q num_airy pixels of (lambda/D)/q per axis, u_k = (k - n/2 + (n%2)/2) (lambda/D)/q, so an
//   even grid runs from -num_airy to num_airy - 1/q lambda/D and contains 0;
// - field E_f(u) = 1/(i lambda f) sum_pupil A(x) exp(i phi(x)) exp(-i 2 pi x.u / (lambda f)) (D/N)^2, f = 1 m;
//   image = |E_f|^2 * focal pixel area (hcipy's Wavefront.power), rows = y, columns = x;
// - tilt a (lambda/D) is the phase phi = 2 pi (a_x x + a_y y) / D.
// What is not modelled: any aberration other than tip/tilt, polychromatic light, detector pixels or noise (the sensor
// noise is added to the centre of gravity by the loop), and any temporal effect.

#include <memory>

#include <Eigen/Core>

namespace aorl::optics {

/// Parameters of the optical system; defaults are the paper's.
struct OpticsParams {
  double diameter_m = 1.0;       ///< Aperture diameter D, m.
  double wavelength_m = 1e-6;    ///< Wavelength lambda, m.
  int pupil_samples = 64;        ///< N, pupil pixels across D.
  int focal_q = 2;               ///< q, focal pixels per lambda/D.
  double focal_num_airy = 16.0;  ///< Field half-width, lambda/D.
};

/// The focal image of a tilted unobscured circular pupil and its centre of gravity.
///
/// Construction precomputes everything; image() and centre_of_gravity() do not allocate.
class TipTiltImager {
 public:
  explicit TipTiltImager(const OpticsParams& params);

  const OpticsParams& params() const { return params_; }

  /// Number of focal pixels along each axis.
  int focal_pixels() const;

  /// Focal pixel centre coordinates along x (and y, identical), lambda/D.
  const Eigen::VectorXd& focal_coordinates() const;

  /// Number of pupil pixels inside the aperture.
  int aperture_pixels() const;

  /// Computes the focal image for a tilt (lambda/D) and returns it (rows = y, columns = x, hcipy's power units).
  /// The reference stays valid until the next call.
  const Eigen::MatrixXd& image(double tilt_x_lambda_d, double tilt_y_lambda_d);

  /// Centre of gravity of the focal image for a tilt, lambda/D (x, y).
  Eigen::Vector2d centre_of_gravity(double tilt_x_lambda_d, double tilt_y_lambda_d);

 private:
  OpticsParams params_;
  // Implementation state (precomputed matrices and work buffers) lives in the .cpp.
  struct Impl;
  struct ImplDeleter {
    void operator()(Impl*) const;
  };
  std::unique_ptr<Impl, ImplDeleter> impl_;
};

}  // namespace aorl::optics
