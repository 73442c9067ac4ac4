#include "aorl/optics/mft.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include "aorl/core/error.hpp"

namespace aorl::optics {

Eigen::VectorXd pupil_axis(int samples, double diameter_m) {
  if (samples < 1) aorl::fail("pupil_samples must be >= 1, got {}", samples);
  if (!(diameter_m > 0.0)) aorl::fail("diameter_m must be > 0, got {}", diameter_m);
  const double delta = diameter_m / samples;
  Eigen::VectorXd x(samples);
  // (2 i - N + 1) / 2 is exact, so the axis is exactly antisymmetric about its centre.
  for (int i = 0; i < samples; ++i) x[i] = 0.5 * (2 * i - samples + 1) * delta;
  return x;
}

int focal_axis_size(int q, double num_airy) {
  if (q < 1) aorl::fail("focal_q must be >= 1, got {}", q);
  if (!(num_airy > 0.0)) aorl::fail("focal_num_airy must be > 0, got {}", num_airy);
  const double n = 2.0 * q * num_airy;
  if (n < 1.0 || n > 1e6) aorl::fail("focal grid of 2 q num_airy = {} pixels per axis is out of range [1, 1e6]", n);
  return static_cast<int>(n);
}

Eigen::VectorXd focal_axis(int q, double num_airy, double spatial_resolution) {
  const int n = focal_axis_size(q, num_airy);
  const double delta = spatial_resolution / q;
  const double zero = delta * (-n / 2.0 + (n % 2) * 0.5);
  Eigen::VectorXd u(n);
  for (int k = 0; k < n; ++k) u[k] = zero + k * delta;
  return u;
}

Eigen::MatrixXd circular_aperture(const Eigen::VectorXd& axis_m, double diameter_m) {
  const double r2 = 0.25 * diameter_m * diameter_m;
  const Eigen::Index n = axis_m.size();
  Eigen::MatrixXd a(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) a(j, i) = axis_m[i] * axis_m[i] + axis_m[j] * axis_m[j] <= r2 ? 1.0 : 0.0;
  }
  return a;
}

namespace {

Eigen::MatrixXcd phase_matrix(const Eigen::VectorXd& out, const Eigen::VectorXd& in) {
  Eigen::MatrixXcd m(out.size(), in.size());
  for (Eigen::Index i = 0; i < in.size(); ++i) {
    for (Eigen::Index k = 0; k < out.size(); ++k) m(k, i) = std::polar(1.0, -out[k] * in[i]);
  }
  return m;
}

}  // namespace

MatrixFourierTransform::MatrixFourierTransform(const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                                               const Eigen::VectorXd& u, const Eigen::VectorXd& v, double input_weight,
                                               double output_weight)
    : mx_(phase_matrix(u, x)),
      my_(phase_matrix(v, y)),
      forward_work_(y.size(), u.size()),
      backward_work_(v.size(), x.size()),
      input_weight_(input_weight),
      output_weight_(output_weight) {
  if (x.size() == 0 || y.size() == 0 || u.size() == 0 || v.size() == 0) {
    aorl::fail("MatrixFourierTransform needs non-empty grids, got {}x{} -> {}x{}", y.size(), x.size(), v.size(),
               u.size());
  }
}

void MatrixFourierTransform::forward(const Eigen::MatrixXcd& field, Eigen::MatrixXcd& out) {
  if (field.rows() != my_.cols() || field.cols() != mx_.cols()) {
    aorl::fail("MatrixFourierTransform::forward: field is {}x{}, expected {}x{}", field.rows(), field.cols(),
               my_.cols(), mx_.cols());
  }
  out.resize(my_.rows(), mx_.rows());
  forward_work_.noalias() = field * mx_.transpose();
  out.noalias() = input_weight_ * (my_ * forward_work_);
}

void MatrixFourierTransform::backward(const Eigen::MatrixXcd& field, Eigen::MatrixXcd& out) {
  if (field.rows() != my_.rows() || field.cols() != mx_.rows()) {
    aorl::fail("MatrixFourierTransform::backward: field is {}x{}, expected {}x{}", field.rows(), field.cols(),
               my_.rows(), mx_.rows());
  }
  out.resize(my_.cols(), mx_.cols());
  backward_work_.noalias() = field * mx_.conjugate();
  const double scale = output_weight_ / (4.0 * std::numbers::pi * std::numbers::pi);
  out.noalias() = scale * (my_.adjoint() * backward_work_);
}

FraunhoferPropagator::FraunhoferPropagator(const Eigen::VectorXd& pupil_axis_m, double pupil_delta_m,
                                           const Eigen::VectorXd& focal_axis_m, double focal_delta_m,
                                           double wavelength_m, double focal_length_m)
    : mft_(pupil_axis_m, pupil_axis_m, focal_axis_m * (2.0 * std::numbers::pi / (wavelength_m * focal_length_m)),
           focal_axis_m * (2.0 * std::numbers::pi / (wavelength_m * focal_length_m)), pupil_delta_m * pupil_delta_m,
           focal_delta_m * focal_delta_m * std::pow(2.0 * std::numbers::pi / (wavelength_m * focal_length_m), 2)),
      focal_work_(focal_axis_m.size(), focal_axis_m.size()),
      wavelength_focal_m2_(wavelength_m * focal_length_m),
      focal_pixel_area_m2_(focal_delta_m * focal_delta_m) {
  if (!(wavelength_m > 0.0)) aorl::fail("wavelength_m must be > 0, got {}", wavelength_m);
  if (!(focal_length_m > 0.0)) aorl::fail("focal_length_m must be > 0, got {}", focal_length_m);
}

void FraunhoferPropagator::field(const Eigen::MatrixXcd& pupil, Eigen::MatrixXcd& focal) {
  mft_.forward(pupil, focal);
  focal *= std::complex<double>(0.0, -1.0 / wavelength_focal_m2_);  // 1 / (i lambda f)
}

void FraunhoferPropagator::power(const Eigen::MatrixXcd& pupil, Eigen::MatrixXd& image) {
  field(pupil, focal_work_);
  image.resize(focal_work_.rows(), focal_work_.cols());
  image = focal_work_.cwiseAbs2() * focal_pixel_area_m2_;
}

}  // namespace aorl::optics
