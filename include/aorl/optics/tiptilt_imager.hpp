#pragma once
// Fraunhofer imaging of a tip/tilted circular pupil onto a focal grid, and the centre of gravity of the image.
//
// Conventions are hcipy v0.7.0's (see tests/data/hcipy/meta.json and docs/optics.md):
// - pupil grid: N x N pixels of D/N, x_i = (i - (N-1)/2) D/N (no pixel at 0 for even N); aperture = 1 where
//   x^2 + y^2 <= (D/2)^2 at pixel centres, else 0;
// - focal grid: n = 2 q num_airy pixels of (lambda/D)/q per axis, u_k = (k - n/2 + (n%2)/2) (lambda/D)/q, so an
//   even grid runs from -num_airy to num_airy - 1/q lambda/D and contains 0;
// - field E_f(u) = 1/(i lambda f) sum_pupil A(x) exp(i phi(x)) exp(-i 2 pi x.u / (lambda f)) (D/N)^2, f = 1 m;
//   image = |E_f|^2 * focal pixel area (hcipy's Wavefront.power), rows = y, columns = x; the pixel area is
//   (lambda f / (D q))^2, so the image, (D/N)^4 / (D q)^2 |sum A exp(i phi) exp(..)|^2, depends on neither
//   lambda nor f;
// - tilt a (lambda/D) is the phase phi = 2 pi (a_x x + a_y y) / D.
// What is not modelled: any aberration other than tip/tilt, polychromatic light, detector pixels or noise (the sensor
// noise is added to the centre of gravity by the loop), and any temporal effect.
//
// Algorithm: the aperture is real and even in x and in y, so for a pure tilt the focal field is real up to the factor
// -i and separable in cosines: E_f(u, v) = -i (D/N)^2 / (lambda f) sum_y cos(2 pi y (v - a_y) / D)
// sum_x A(x, y) cos(2 pi x (u - a_x) / D), u and v in lambda/D. Folding to x, y >= 0 and writing the quarter disc as
// a staircase of K nested rectangles turns the image into one real product of an n x K by a K x n matrix
// (K ~ 0.6 N/2), built from cosine tables precomputed in the constructor and N sines and cosines per call. The centre
// of gravity needs only the image marginals, which the K x K Gram matrices of the two factors give more cheaply when
// K is small next to n. Details and timings: docs/optics.md, benchmarks/RESULTS.md.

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
  /// Precomputes the aperture, the focal grid and the cosine tables. Throws aorl::Error naming the parameter if
  /// diameter_m <= 0, wavelength_m <= 0, pupil_samples < 2, focal_q < 1, focal_num_airy <= 0 or 2 q num_airy < 1.
  explicit TipTiltImager(const OpticsParams& params);

  /// The parameters the imager was built with.
  const OpticsParams& params() const { return params_; }

  /// Number of focal pixels along each axis, int(2 q num_airy).
  int focal_pixels() const;

  /// Focal pixel centre coordinates along x (and y, identical), lambda/D.
  const Eigen::VectorXd& focal_coordinates() const;

  /// Number of pupil pixels inside the aperture.
  int aperture_pixels() const;

  /// Power through the pupil for a unit field (1 W/m^2), W: aperture_pixels() (D/N)^2. The image sums to this over an
  /// infinite focal field.
  double pupil_power() const;

  /// Number of rectangles in the staircase decomposition of the quarter aperture (the inner dimension of the product).
  int staircase_steps() const;

  /// Computes the focal image for a tilt (lambda/D) and returns it: power per focal pixel in W for a 1 W/m^2 pupil
  /// field (hcipy's Wavefront.power), rows = y, columns = x. The buffer may be overwritten by the next call of image()
  /// or centre_of_gravity(). Does not allocate.
  const Eigen::MatrixXd& image(double tilt_x_lambda_d, double tilt_y_lambda_d);

  /// Centre of gravity sum(I u) / sum(I) of the focal image for a tilt (lambda/D), in lambda/D (x, y). Where it is
  /// cheaper it works from the image marginals without forming the image, so the buffer returned by image() is not
  /// updated. Does not allocate.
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
