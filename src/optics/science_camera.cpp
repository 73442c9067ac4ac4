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
      focal_axis_(focal_axis(params.focal_q, params.focal_num_airy)) {
  if (!(params.wavelength_m > 0.0)) {
    fail("science: key 'science.wavelength_m' = {} must be positive", params.wavelength_m);
  }
  if (aperture.size() != static_cast<Eigen::Index>(samples) * samples) {
    fail("science: the aperture has {} pixels, expected {}", aperture.size(), samples * samples);
  }
  const Eigen::VectorXd x = pupil_axis(samples, diameter_m);
  const auto nf = focal_axis_.size();
  const int n = samples;
  half_ = (n + 1) / 2;
  cos_.resize(nf, half_);
  sin_.resize(nf, half_);
  for (Eigen::Index k = 0; k < nf; ++k) {
    for (int i = 0; i < half_; ++i) {
      const double theta = 2.0 * std::numbers::pi * focal_axis_[k] * x[i] / diameter_m;
      cos_(k, i) = std::cos(theta);
      sin_(k, i) = std::sin(theta);
    }
  }
  cos_t_ = cos_.transpose();
  sin_t_ = sin_.transpose();
  field_real_.resize(n, n);
  field_imag_.resize(n, n);
  pr_.resize(n, half_);
  pi_.resize(n, half_);
  qr_.resize(n, half_);
  qi_.resize(n, half_);
  hr_.resize(n, nf);
  hi_.resize(n, nf);
  p2r_.resize(half_, nf);
  p2i_.resize(half_, nf);
  q2r_.resize(half_, nf);
  q2i_.resize(half_, nf);
  focal_real_.resize(nf, nf);
  focal_imag_.resize(nf, nf);

  // The aperture's own transform (the coronagraph's mode), and the unaberrated peak.
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix) {
      field_real_(iy, ix) = aperture[iy * n + ix];
      field_imag_(iy, ix) = 0.0;
    }
  }
  transform();
  aperture_real_ = focal_real_;
  aperture_imag_ = focal_imag_;
  peak_ = (focal_real_.cwiseAbs2() + focal_imag_.cwiseAbs2()).maxCoeff();

  // Annuli [k - 0.5, k + 0.5) lambda/D, k = 1 .. K inside the field.
  const int annuli = static_cast<int>(std::floor(params.focal_num_airy - 0.5));
  separations_ = Eigen::VectorXd::LinSpaced(std::max(annuli, 0), 1.0, std::max(annuli, 1));
  annulus_count_ = Eigen::VectorXd::Zero(separations_.size());
  bin_.resize(nf, nf);
  // Radii as hcipy bins them, from the focal coordinates in radians (pixels exactly on an annulus edge fall as
  // hcipy's rounding puts them).
  const double resolution = params.wavelength_m / diameter_m;
  const Eigen::VectorXd axis_rad = focal_axis(params.focal_q, params.focal_num_airy, resolution);
  for (Eigen::Index j = 0; j < nf; ++j) {
    for (Eigen::Index i = 0; i < nf; ++i) {
      const double r = std::hypot(axis_rad[i], axis_rad[j]) / resolution;
      const int k = static_cast<int>(std::floor(r + 0.5));
      bin_(j, i) = (k >= 1 && k <= annuli) ? k - 1 : -1;
      if (bin_(j, i) >= 0) annulus_count_[bin_(j, i)] += 1.0;
    }
  }
}

void ScienceCamera::transform() {
  const int n = samples_, h = half_;
  const bool odd = n % 2 != 0;
  // Fold along x: P = E_i + E_j, Q = E_i - E_j for column pairs (i, j = N-1-i).
  for (int i = 0; i < h; ++i) {
    const int j = n - 1 - i;
    const bool middle = odd && i == j;
    for (int y = 0; y < n; ++y) {
      const double ar = field_real_(y, i), ai = field_imag_(y, i);
      const double br = middle ? 0.0 : field_real_(y, j), bi = middle ? 0.0 : field_imag_(y, j);
      pr_(y, i) = ar + br;
      pi_(y, i) = ai + bi;
      qr_(y, i) = ar - br;
      qi_(y, i) = ai - bi;
    }
  }
  // H = P C^T - i Q S^T (N x nf).
  hr_.noalias() = pr_ * cos_t_;
  hr_.noalias() += qi_ * sin_t_;
  hi_.noalias() = pi_ * cos_t_;
  hi_.noalias() -= qr_ * sin_t_;
  // Fold along y, then F = C P2 - i S Q2 (nf x nf).
  const auto nf = hr_.cols();
  for (Eigen::Index k = 0; k < nf; ++k) {
    for (int i = 0; i < h; ++i) {
      const int j = n - 1 - i;
      const bool middle = odd && i == j;
      const double ar = hr_(i, k), ai = hi_(i, k);
      const double br = middle ? 0.0 : hr_(j, k), bi = middle ? 0.0 : hi_(j, k);
      p2r_(i, k) = ar + br;
      p2i_(i, k) = ai + bi;
      q2r_(i, k) = ar - br;
      q2i_(i, k) = ai - bi;
    }
  }
  focal_real_.noalias() = cos_ * p2r_;
  focal_real_.noalias() += sin_ * q2i_;
  focal_imag_.noalias() = cos_ * p2i_;
  focal_imag_.noalias() -= sin_ * q2r_;
}

double ScienceCamera::observe(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, Eigen::MatrixXd& psf,
                              Eigen::MatrixXd* coronagraph) {
  const int n = samples_;
  // The pupil field, its sum (Strehl) and its projection on the aperture (the coronagraph's mode).
  double sum_r = 0.0, sum_i = 0.0, mode_r = 0.0, mode_i = 0.0;
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix) {
      const int idx = iy * n + ix;
      const double a = aperture_[idx];
      double er = 0.0, ei = 0.0;
      if (a != 0.0) {
        er = a * std::cos(phase_rad[idx]);
        ei = a * std::sin(phase_rad[idx]);
      }
      field_real_(iy, ix) = er;
      field_imag_(iy, ix) = ei;
      sum_r += er;
      sum_i += ei;
      mode_r += a * er;
      mode_i += a * ei;
    }
  }
  transform();
  const auto nf = focal_real_.rows();
  psf.resize(nf, nf);
  psf = (focal_real_.cwiseAbs2() + focal_imag_.cwiseAbs2()) / peak_;
  if (coronagraph) {
    // The perfect coronagraph: F - c F_A with c = sum(A E) / sum(A^2).
    const double cr = mode_r / aperture_sum2_, ci = mode_i / aperture_sum2_;
    coronagraph->resize(nf, nf);
    for (Eigen::Index i = 0; i < nf; ++i) {
      for (Eigen::Index j = 0; j < nf; ++j) {
        const double fr = focal_real_(j, i) - (cr * aperture_real_(j, i) - ci * aperture_imag_(j, i));
        const double fi = focal_imag_(j, i) - (cr * aperture_imag_(j, i) + ci * aperture_real_(j, i));
        (*coronagraph)(j, i) = (fr * fr + fi * fi) / peak_;
      }
    }
  }
  return (sum_r * sum_r + sum_i * sum_i) / (aperture_sum_ * aperture_sum_);
}

void ScienceCamera::image(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, bool coronagraph,
                          Eigen::MatrixXd& image) {
  if (coronagraph) {
    observe(phase_rad, coronagraph_work_, &image);
  } else {
    observe(phase_rad, image, nullptr);
  }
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
