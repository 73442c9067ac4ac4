#include "aorl/optics/shack_hartmann.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include "aorl/core/error.hpp"

namespace aorl::optics {

ShackHartmann::ShackHartmann(const ShackHartmannParams& params, const Eigen::VectorXd& aperture, int samples)
    : params_(params), samples_(samples), aperture_(aperture) {
  const int n = params.lenslets;
  if (n < 1) fail("wfs: key 'wfs.lenslets' = {} must be at least 1", n);
  if (samples % n != 0) {
    fail("wfs: key 'wfs.lenslets' = {} does not divide the {} pupil samples (telescope.pupil_samples): each lenslet "
         "must cover a whole number of pupil pixels", n, samples);
  }
  if (params.detector_pixels < 1) {
    fail("wfs: key 'wfs.detector_pixels' = {} must be at least 1", params.detector_pixels);
  }
  if (!(params.pixel_scale_lambda_d > 0.0)) {
    fail("wfs: key 'wfs.pixel_scale_lambda_d' = {} must be positive", params.pixel_scale_lambda_d);
  }
  if (aperture.size() != static_cast<Eigen::Index>(samples) * samples) {
    fail("wfs: the aperture has {} pixels, expected {}", aperture.size(), samples * samples);
  }
  const int p = samples / n, q = params.detector_pixels;
  pupil_pixels_ = p;

  // Lenslet windows: edges on the pupil edge, or shifted by half a lenslet so one is centred on the axis.
  const int shift = params.lenslet_on_axis ? p / 2 : 0;
  if (params.lenslet_on_axis && p % 2 != 0) {
    fail("wfs: a lenslet on the axis needs an even number of pupil pixels per lenslet, got {} (wfs.lenslets)", p);
  }
  std::vector<Lenslet> all;
  const int first = params.lenslet_on_axis ? -1 : 0, last = params.lenslet_on_axis ? n : n - 1;
  for (int ly = first; ly <= last; ++ly) {
    for (int lx = first; lx <= last; ++lx) {
      Lenslet l{lx * p + shift, ly * p + shift, 0.0};
      for (int y = std::max(0, l.y0); y < std::min(samples, l.y0 + p); ++y) {
        for (int x = std::max(0, l.x0); x < std::min(samples, l.x0 + p); ++x) {
          l.flux += aperture[y * samples + x] * aperture[y * samples + x];
        }
      }
      if (l.flux > 0.0) all.push_back(l);
    }
  }
  double max_flux = 0.0;
  for (const Lenslet& l : all) max_flux = std::max(max_flux, l.flux);
  double total_flux = 0.0;
  for (const Lenslet& l : all) {
    if (l.flux >= params.valid_threshold * max_flux) valid_.push_back(l);
    total_flux += l.flux;
  }
  if (valid_.empty()) fail("wfs: no valid lenslet (wfs.valid_threshold = {})", params.valid_threshold);

  // W(k, i) = exp(-i 2 pi u_k x_i / d), u_k = (k - (q-1)/2) s lambda/d, x_i = (i - (p-1)/2) d / p.
  positions_.resize(q);
  for (int k = 0; k < q; ++k) positions_[k] = (k - 0.5 * (q - 1)) * params.pixel_scale_lambda_d;
  w_.resize(q, p);
  for (int k = 0; k < q; ++k) {
    for (int i = 0; i < p; ++i) {
      w_(k, i) = std::polar(1.0, -2.0 * std::numbers::pi * positions_[k] * (i - 0.5 * (p - 1)) / p);
    }
  }
  field_.resize(p, p);
  half_.resize(q, p);
  focal_.resize(q, q);
  image_.resize(q, q);
  w_real_.resize(static_cast<std::size_t>(q) * p);
  w_imag_.resize(static_cast<std::size_t>(q) * p);
  for (int k = 0; k < q; ++k) {
    for (int i = 0; i < p; ++i) {
      w_real_[static_cast<std::size_t>(k) * p + i] = w_(k, i).real();
      w_imag_[static_cast<std::size_t>(k) * p + i] = w_(k, i).imag();
    }
  }
  work_.resize(2 * static_cast<std::size_t>(p) * p + 2 * static_cast<std::size_t>(q) * p);

  // The photon scale makes the flat wavefront's images over the whole pupil hold photons_per_frame: the valid
  // lenslets' flat images are measured once and scaled by the flux of all lenslets over that of the valid ones.
  reference_.resize(2 * valid());
  double detected = 0.0, valid_flux = 0.0;
  for (const Lenslet& l : valid_) {
    field_.setZero();
    for (int y = std::max(0, -l.y0); y < std::min(p, samples - l.y0); ++y) {
      for (int x = std::max(0, -l.x0); x < std::min(p, samples - l.x0); ++x) {
        field_(y, x) = aperture[(l.y0 + y) * samples + l.x0 + x];
      }
    }
    half_.noalias() = w_ * field_;
    focal_.noalias() = half_ * w_.transpose();
    detected += focal_.cwiseAbs2().sum();
    valid_flux += l.flux;
  }
  detected *= total_flux / valid_flux;
  photons_per_unit_ = params.photons_per_frame / detected;
  measure(Eigen::VectorXd::Zero(aperture.size()), nullptr, reference_);
}

void ShackHartmann::centroid(const Eigen::MatrixXd& image, double& x, double& y) const {
  // Centre of gravity, lambda/d; 0 for an empty (or all-negative, read noise) image.
  const int q = params_.detector_pixels;
  double total = 0.0, sx = 0.0, sy = 0.0;
  for (int i = 0; i < q; ++i) {
    for (int j = 0; j < q; ++j) {
      const double value = image(j, i);
      total += value;
      sx += value * positions_[i];
      sy += value * positions_[j];
    }
  }
  x = total > 0.0 ? sx / total : 0.0;
  y = total > 0.0 ? sy / total : 0.0;
}

Eigen::Vector2d ShackHartmann::lenslet_centre_px(int i) const {
  const Lenslet& l = valid_[static_cast<std::size_t>(i)];
  const double c = 0.5 * (samples_ - 1);
  return {l.x0 + 0.5 * (pupil_pixels_ - 1) - c, l.y0 + 0.5 * (pupil_pixels_ - 1) - c};
}

void ShackHartmann::measure(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, Rng* noise,
                            Eigen::Ref<Eigen::VectorXd> slopes, Eigen::VectorXd* noise_free) {
  const int p = pupil_pixels_, q = params_.detector_pixels, n = samples_;
  const int count = valid();
  const bool noisy = noise != nullptr && params_.photons_per_frame > 0.0;
  has_spare_ = false;  // each frame's noise depends only on the stream's position
  const double* wr = w_real_.data();  // q x p, row-major
  const double* wi = w_imag_.data();
  double* er = work_.data();          // p x p field
  double* ei = er + p * p;
  double* hr = ei + p * p;            // q x p: the transform along y
  double* hi = hr + q * p;
  for (int v = 0; v < count; ++v) {
    const Lenslet& l = valid_[static_cast<std::size_t>(v)];
    // The lenslet's pupil field, zero outside the grid.
    for (int y = 0; y < p; ++y) {
      const int gy = l.y0 + y;
      for (int x = 0; x < p; ++x) {
        const int gx = l.x0 + x;
        double a = 0.0, phi = 0.0;
        if (gy >= 0 && gy < n && gx >= 0 && gx < n) {
          a = aperture_[gy * n + gx];
          phi = phase_rad[gy * n + gx];
        }
        er[y * p + x] = a == 0.0 ? 0.0 : a * std::cos(phi);
        ei[y * p + x] = a == 0.0 ? 0.0 : a * std::sin(phi);
      }
    }
    // Its spot: F = W E W^T (rows y, columns x), by two small complex products.
    for (int k = 0; k < q; ++k) {
      for (int x = 0; x < p; ++x) {
        double sr = 0.0, si = 0.0;
        for (int y = 0; y < p; ++y) {
          const double ar = wr[k * p + y], ai = wi[k * p + y], br = er[y * p + x], bi = ei[y * p + x];
          sr += ar * br - ai * bi;
          si += ar * bi + ai * br;
        }
        hr[k * p + x] = sr;
        hi[k * p + x] = si;
      }
    }
    for (int k = 0; k < q; ++k) {
      for (int j = 0; j < q; ++j) {
        double sr = 0.0, si = 0.0;
        for (int x = 0; x < p; ++x) {
          const double ar = hr[k * p + x], ai = hi[k * p + x], br = wr[j * p + x], bi = wi[j * p + x];
          sr += ar * br - ai * bi;
          si += ar * bi + ai * br;
        }
        image_(k, j) = sr * sr + si * si;  // detector row k (y), column j (x)
      }
    }
    if (noise_free) centroid(image_, (*noise_free)[v], (*noise_free)[count + v]);
    if (noisy) {
      for (int j = 0; j < q; ++j) {
        for (int i = 0; i < q; ++i) image_(j, i) = detect(*noise, image_(j, i) * photons_per_unit_);
      }
    }
    double sx = 0.0, sy = 0.0;
    centroid(image_, sx, sy);
    slopes[v] = sx;
    slopes[count + v] = sy;
  }
}

double ShackHartmann::normal(Rng& rng) {
  // Marsaglia's polar method, both of the pair used: the second is kept for the next call within the same frame.
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u = 0.0, v = 0.0, s = 0.0;
  do {
    u = uniform(rng, -1.0, 1.0);
    v = uniform(rng, -1.0, 1.0);
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double scale = std::sqrt(-2.0 * std::log(s) / s);
  spare_ = v * scale;
  has_spare_ = true;
  return u * scale;
}

double ShackHartmann::detect(Rng& rng, double mean) {
  // Photons: Poisson by inversion of its distribution below 10, else the normal approximation, which then also
  // takes the read noise as one deviate of variance mean + r^2.
  const double read = params_.read_noise_e;
  if (mean >= 10.0) return mean + std::sqrt(mean + read * read) * normal(rng);
  double photons = 0.0;
  if (mean > 0.0) {
    const double u = uniform(rng, 0.0, 1.0);
    double p = std::exp(-mean), cdf = p;
    while (u > cdf && photons < 100.0) {
      photons += 1.0;
      p *= mean / photons;
      cdf += p;
    }
  }
  return read > 0.0 ? photons + read * normal(rng) : photons;
}

Eigen::MatrixXd interaction_matrix(DeformableMirror& dm, ShackHartmann& sensor, double wavelength_m,
                                   double amplitude_m) {
  const Eigen::Index pixels = static_cast<Eigen::Index>(sensor.samples()) * sensor.samples();
  Eigen::MatrixXd matrix(sensor.slopes_size(), dm.actuators());
  Eigen::VectorXd commands = Eigen::VectorXd::Zero(dm.actuators()), surface(pixels), plus(sensor.slopes_size()),
                  minus(sensor.slopes_size());
  const double to_phase = 4.0 * std::numbers::pi / wavelength_m;  // reflection doubles the path
  for (int k = 0; k < dm.actuators(); ++k) {
    commands[k] = amplitude_m;
    dm.surface_exact(commands, surface);
    sensor.measure(to_phase * surface, nullptr, plus);
    commands[k] = -amplitude_m;
    dm.surface_exact(commands, surface);
    sensor.measure(to_phase * surface, nullptr, minus);
    commands[k] = 0.0;
    matrix.col(k) = (plus - minus) / (2.0 * amplitude_m);
  }
  return matrix;
}

}  // namespace aorl::optics
