#include "aorl/optics/science_camera.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include "aorl/core/error.hpp"

namespace aorl::optics {
ScienceCamera::ScienceCamera(const ScienceParams& params, const Eigen::VectorXd& aperture, int samples,
                             double diameter_m)
    : params_(params),
      samples_(samples),
      aperture_(aperture),
      aperture_sum_(aperture.sum()),
      aperture_sum2_(aperture.squaredNorm()),
      focal_axis_(focal_axis(params.focal_q, params.focal_num_airy)),
      field_(samples, samples) {
  if (!(params.wavelength_m > 0.0)) {
    fail("science: key 'science.wavelength_m' = {} must be positive", params.wavelength_m);
  }
  if (aperture.size() != static_cast<Eigen::Index>(samples) * samples) {
    fail("science: the aperture has {} pixels, expected {}", aperture.size(), samples * samples);
  }
  const Eigen::VectorXd x = pupil_axis(samples, diameter_m);
  const auto nf = focal_axis_.size();
  my_.resize(nf, samples);
  for (Eigen::Index k = 0; k < nf; ++k) {
    for (int i = 0; i < samples; ++i) {
      my_(k, i) = std::polar(1.0, -2.0 * std::numbers::pi * focal_axis_[k] * x[i] / diameter_m);
    }
  }
  mx_t_ = my_.transpose();
  half_.resize(samples, nf);
  focal_.resize(nf, nf);
  // The unaberrated peak, at the origin for a centro-symmetric pupil: take the image's maximum.
  Eigen::MatrixXd flat;
  peak_ = 1.0;
  image(Eigen::VectorXd::Zero(aperture.size()), false, flat);
  peak_ = flat.maxCoeff();

  // Annuli [k - 0.5, k + 0.5) lambda/D, k = 1 .. K inside the field.
  const auto n = focal_axis_.size();
  const int annuli = static_cast<int>(std::floor(params.focal_num_airy - 0.5));
  separations_ = Eigen::VectorXd::LinSpaced(std::max(annuli, 0), 1.0, std::max(annuli, 1));
  annulus_count_ = Eigen::VectorXd::Zero(separations_.size());
  bin_.resize(n, n);
  // Radii as hcipy bins them, from the focal coordinates in radians (pixels exactly on an annulus edge fall as
  // hcipy's rounding puts them).
  const Eigen::VectorXd axis_rad = focal_axis(params.focal_q, params.focal_num_airy, params.wavelength_m / diameter_m);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < n; ++i) {
      const double r = std::hypot(axis_rad[i], axis_rad[j]) / (params.wavelength_m / diameter_m);
      const int k = static_cast<int>(std::floor(r + 0.5));
      bin_(j, i) = (k >= 1 && k <= annuli) ? k - 1 : -1;
      if (bin_(j, i) >= 0) annulus_count_[bin_(j, i)] += 1.0;
    }
  }
}

void ScienceCamera::image(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, bool coronagraph,
                          Eigen::MatrixXd& image) {
  const int n = samples_;
  std::complex<double> mode(0.0, 0.0);
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix) {
      const int idx = iy * n + ix;
      const std::complex<double> e = aperture_[idx] * std::polar(1.0, phase_rad[idx]);
      field_(iy, ix) = e;
      mode += aperture_[idx] * e;
    }
  }
  if (coronagraph) {
    // The perfect coronagraph removes the projection of the field on the aperture.
    mode /= aperture_sum2_;
    for (int iy = 0; iy < n; ++iy) {
      for (int ix = 0; ix < n; ++ix) field_(iy, ix) -= aperture_[iy * n + ix] * mode;
    }
  }
  half_.noalias() = field_ * mx_t_;
  focal_.noalias() = my_ * half_;
  image.resize(focal_.rows(), focal_.cols());
  image = focal_.cwiseAbs2() / peak_;
}

double ScienceCamera::strehl(const Eigen::Ref<const Eigen::VectorXd>& phase_rad) const {
  std::complex<double> sum(0.0, 0.0);
  for (Eigen::Index i = 0; i < aperture_.size(); ++i) {
    if (aperture_[i] != 0.0) sum += aperture_[i] * std::polar(1.0, phase_rad[i]);
  }
  return std::norm(sum) / (aperture_sum_ * aperture_sum_);
}

void ScienceCamera::contrast_curve(const Eigen::MatrixXd& image, Eigen::Ref<Eigen::VectorXd> curve) const {
  curve.setZero();
  for (Eigen::Index j = 0; j < bin_.rows(); ++j) {
    for (Eigen::Index i = 0; i < bin_.cols(); ++i) {
      if (bin_(j, i) >= 0) curve[bin_(j, i)] += image(j, i);
    }
  }
  curve.array() /= annulus_count_.array();
}

}  // namespace aorl::optics
