#pragma once
// General matrix Fourier transform between separable Cartesian grids (hcipy's MatrixFourierTransform) and a
// Fraunhofer propagator built on it. These handle an arbitrary complex pupil field; the tip/tilt imager uses a faster
// real-valued path and is checked against them.

#include <Eigen/Core>

namespace aorl::optics {

/// Pupil pixel centres along one axis, m: x_i = (i - (samples - 1) / 2) diameter / samples, i = 0 .. samples - 1
/// (hcipy's make_pupil_grid). Throws aorl::Error if samples < 1 or diameter_m <= 0.
Eigen::VectorXd pupil_axis(int samples, double diameter_m);

/// Number of focal pixels along one axis, int(2 q num_airy) as in hcipy's make_focal_grid.
/// Throws aorl::Error if q < 1, num_airy <= 0 or the grid would be empty.
int focal_axis_size(int q, double num_airy);

/// Focal pixel centres along one axis, in the unit of spatial_resolution (lambda f / D in m for physical units, 1 for
/// lambda/D): u_k = (k - n/2 + (n % 2)/2) spatial_resolution / q, n = focal_axis_size(q, num_airy).
Eigen::VectorXd focal_axis(int q, double num_airy, double spatial_resolution = 1.0);

/// Binary circular aperture on the square grid axis x (columns) by axis x (rows): 1 where x^2 + y^2 <= (D/2)^2 at
/// pixel centres, else 0.
Eigen::MatrixXd circular_aperture(const Eigen::VectorXd& axis_m, double diameter_m);

/// Discrete Fourier transform between separable grids by two matrix products:
/// out(v_l, u_k) = weight * sum_{j,i} in(y_j, x_i) exp(-i (u_k x_i + v_l y_j)), with u, v angular frequencies.
/// Matrices are stored with rows = y (or v) and columns = x (or u).
class MatrixFourierTransform {
 public:
  /// Builds the transform from input coordinates x, y (any unit) to output angular frequencies u, v (rad per input
  /// unit); input_weight is the area of an input pixel and output_weight that of an output pixel (for backward()).
  MatrixFourierTransform(const Eigen::VectorXd& x, const Eigen::VectorXd& y, const Eigen::VectorXd& u,
                         const Eigen::VectorXd& v, double input_weight, double output_weight);

  /// Forward transform of a field with rows = y, columns = x into out (rows = v, columns = u). Does not allocate when
  /// out already has the output shape.
  void forward(const Eigen::MatrixXcd& field, Eigen::MatrixXcd& out);

  /// Inverse direction: out(y_j, x_i) = output_weight / (2 pi)^2 sum_{l,k} in(v_l, u_k) exp(+i (u_k x_i + v_l y_j)).
  void backward(const Eigen::MatrixXcd& field, Eigen::MatrixXcd& out);

  Eigen::Index input_rows() const { return my_.cols(); }
  Eigen::Index input_cols() const { return mx_.cols(); }
  Eigen::Index output_rows() const { return my_.rows(); }
  Eigen::Index output_cols() const { return mx_.rows(); }

 private:
  Eigen::MatrixXcd mx_;  // exp(-i u_k x_i), output columns x input columns.
  Eigen::MatrixXcd my_;  // exp(-i v_l y_j), output rows x input rows.
  Eigen::MatrixXcd forward_work_;
  Eigen::MatrixXcd backward_work_;
  double input_weight_;
  double output_weight_;
};

/// Fraunhofer propagation from a square pupil grid to a square focal grid (hcipy's FraunhoferPropagator with its
/// MatrixFourierTransform): E_f(u) = 1/(i lambda f) sum_x E(x) exp(-i 2 pi x.u / (lambda f)) (pupil pixel area).
class FraunhoferPropagator {
 public:
  /// pupil_axis_m: pupil pixel centres (m), pupil pixel pupil_delta_m; focal_axis_m: focal pixel centres (m) with
  /// pixel focal_delta_m; wavelength_m and focal_length_m in m.
  FraunhoferPropagator(const Eigen::VectorXd& pupil_axis_m, double pupil_delta_m, const Eigen::VectorXd& focal_axis_m,
                       double focal_delta_m, double wavelength_m, double focal_length_m);

  /// Focal electric field of a pupil field (rows = y, columns = x), in sqrt(W)/m for a pupil field in sqrt(W)/m.
  void field(const Eigen::MatrixXcd& pupil, Eigen::MatrixXcd& focal);

  /// Power per focal pixel, |E_f|^2 times the focal pixel area (hcipy's Wavefront.power), W for a pupil field in
  /// sqrt(W)/m.
  void power(const Eigen::MatrixXcd& pupil, Eigen::MatrixXd& image);

 private:
  MatrixFourierTransform mft_;
  Eigen::MatrixXcd focal_work_;
  double wavelength_focal_m2_;
  double focal_pixel_area_m2_;
};

}  // namespace aorl::optics
