#include "aorl/disturbance/phase_screen.hpp"

#include <cmath>
#include <complex>
#include <algorithm>
#include <cstring>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/FFT>

#include "aorl/core/error.hpp"

namespace aorl::disturbance {
namespace {

constexpr double kNu = 5.0 / 6.0;

// (L0/r0)^(5/3) Gamma(11/6) / (2^(5/6) pi^(8/3)) (24/5 Gamma(6/5))^(5/6), the scale of B(r).
double covariance_scale(double r0_m, double outer_scale_m) {
  const double pi = std::numbers::pi;
  return std::pow(outer_scale_m / r0_m, 5.0 / 3.0) * std::tgamma(11.0 / 6.0) / (std::pow(2.0, 5.0 / 6.0) *
         std::pow(pi, 8.0 / 3.0)) * std::pow(24.0 / 5.0 * std::tgamma(6.0 / 5.0), 5.0 / 6.0);
}

// x^(5/6) K_{5/6}(x), with its limit Gamma(5/6) 2^(-1/6) at x = 0.
double scaled_bessel(double x) {
  if (x < 1e-10) return std::tgamma(kNu) * std::pow(2.0, kNu - 1.0);
  return std::pow(x, kNu) * std::cyl_bessel_k(kNu, x);
}

// The smallest 2^a 3^b >= n (sizes the FFT handles fastest).
int fft_size(int n) {
  int best = 1 << 30;
  for (int p2 = 1; p2 < 2 * n; p2 *= 2) {
    for (int p = p2; p < 2 * n; p *= 3) {
      if (p >= n && p < best) best = p;
    }
  }
  return best;
}

}  // namespace

double cn2_from_fried(double r0_m) {
  const double k = 2.0 * std::numbers::pi / kTurbulenceWavelengthM;
  return std::pow(r0_m, -5.0 / 3.0) / (0.423 * k * k);
}

double von_karman_covariance(double r_m, double r0_m, double outer_scale_m) {
  return covariance_scale(r0_m, outer_scale_m) * scaled_bessel(2.0 * std::numbers::pi * r_m / outer_scale_m);
}

double von_karman_structure_function(double r_m, double r0_m, double outer_scale_m) {
  return 2.0 * (von_karman_covariance(0.0, r0_m, outer_scale_m) - von_karman_covariance(r_m, r0_m, outer_scale_m));
}

double von_karman_psd(double k_cycles_per_m, double r0_m, double outer_scale_m) {
  return 0.0228956 * std::pow(r0_m, -5.0 / 3.0) *
         std::pow(k_cycles_per_m * k_cycles_per_m + 1.0 / (outer_scale_m * outer_scale_m), -11.0 / 6.0);
}

// ---------------------------------------------------------------------------------------------------------------
// The extending screen.

InfinitePhaseScreen::InfinitePhaseScreen(const PhaseScreenParams& params)
    : params_(params), size_(params.samples + 4) {
  if (params.samples < 4) fail("phase screen: samples = {} must be at least 4", params.samples);
  if (!(params.delta_m > 0.0)) fail("phase screen: pixel pitch {} m must be positive", params.delta_m);
  if (!(params.r0_m > 0.0)) fail("phase screen: r0 = {} m must be positive", params.r0_m);
  if (!(params.outer_scale_m > 0.0)) fail("phase screen: outer scale L0 = {} m must be positive", params.outer_scale_m);
  const int m = size_;

  // Stencil: the two nearest lines in full, then lines at 3, 4, 6, 8, 12, 16, ... pixels (up to the buffer's
  // width), each sub-sampled every d/4 pixels and always including both ends.
  for (int d = 1; d <= 2; ++d) {
    for (int j = 0; j < m; ++j) stencil_.emplace_back(d, j);
  }
  for (int base = 2; base < m; base *= 2) {
    for (int d : {base + base / 2, 2 * base}) {
      if (d > m - 1) break;
      const int stride = std::max(1, d / 4);
      for (int j = 0; j < m; j += stride) stencil_.emplace_back(d, j);
      if ((m - 1) % stride != 0) stencil_.emplace_back(d, m - 1);
    }
  }
  const auto s = static_cast<Eigen::Index>(stencil_.size());

  // Covariances between the new line (distance 0, index i) and the stencil.
  const double dx = params.delta_m;
  auto cov = [&](double da, double db) {
    return von_karman_covariance(dx * std::hypot(da, db), params.r0_m, params.outer_scale_m);
  };
  Eigen::MatrixXd czz(s, s), cxz(m, s), cxx(m, m);
  for (Eigen::Index p = 0; p < s; ++p) {
    for (Eigen::Index q = 0; q < s; ++q) {
      czz(p, q) = cov(stencil_[p].first - stencil_[q].first, stencil_[p].second - stencil_[q].second);
    }
    for (int i = 0; i < m; ++i) cxz(i, p) = cov(stencil_[p].first, stencil_[p].second - i);
  }
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < m; ++k) cxx(i, k) = cov(0.0, i - k);
  }
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(czz);
  a_ = ldlt.solve(cxz.transpose()).transpose();
  Eigen::MatrixXd conditional = cxx - a_ * cxz.transpose();
  conditional = 0.5 * (conditional + conditional.transpose());
  // B from the eigen-decomposition, negative round-off eigenvalues clamped to zero.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(conditional);
  b_ = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();

  z_.resize(s);
  w_.resize(m);
  line_.resize(m);
  buffer_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m) * m);
  interp_.resize(static_cast<Eigen::Index>(params.samples + 3) * params.samples);
  reset(0);
}

void InfinitePhaseScreen::fft_screen() {
  // An FFT screen on P >= 2M pixels, cropped to M x M, plus three levels of 3 x 3 subharmonics (Lane et al. 1992)
  // for the scales beyond the FFT grid.
  const int m = size_;
  const int p = fft_size(2 * m);
  const double dx = params_.delta_m;
  const double df = 1.0 / (p * dx);
  const double r0 = params_.r0_m, l0 = params_.outer_scale_m;
  Eigen::MatrixXcd spectrum(p, p);
  for (int l = 0; l < p; ++l) {
    const double fy = (l < p / 2 ? l : l - p) * df;
    for (int k = 0; k < p; ++k) {
      const double fx = (k < p / 2 ? k : k - p) * df;
      const double amplitude = (k == 0 && l == 0) ? 0.0 : std::sqrt(von_karman_psd(std::hypot(fx, fy), r0, l0)) * df;
      const double re = standard_normal(rng_);
      const double im = standard_normal(rng_);
      spectrum(l, k) = std::complex<double>(re, im) * amplitude;
    }
  }
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> in(p), out(p);
  for (int l = 0; l < p; ++l) {  // along x
    for (int k = 0; k < p; ++k) in[k] = spectrum(l, k);
    fft.fwd(out, in);
    for (int k = 0; k < p; ++k) spectrum(l, k) = out[k];
  }
  for (int k = 0; k < m; ++k) {  // along y, only the columns kept
    for (int l = 0; l < p; ++l) in[l] = spectrum(l, k);
    fft.fwd(out, in);
    for (int r = 0; r < m; ++r) buffer_[static_cast<Eigen::Index>(r) * m + k] = out[r].real();
  }

  Eigen::VectorXd sub = Eigen::VectorXd::Zero(buffer_.size());
  Eigen::VectorXcd ex(m), ey(m);
  for (int level = 1; level <= 3; ++level) {
    const double dfp = df / std::pow(3.0, level);
    for (int b = -1; b <= 1; ++b) {
      for (int r = 0; r < m; ++r) ey[r] = std::polar(1.0, 2.0 * std::numbers::pi * dfp * b * r * dx);
      for (int a = -1; a <= 1; ++a) {
        if (a == 0 && b == 0) continue;
        const double amplitude = std::sqrt(von_karman_psd(dfp * std::hypot(a, b), r0, l0)) * dfp;
        const std::complex<double> c(standard_normal(rng_) * amplitude, standard_normal(rng_) * amplitude);
        for (int k = 0; k < m; ++k) ex[k] = c * std::polar(1.0, 2.0 * std::numbers::pi * dfp * a * k * dx);
        for (int r = 0; r < m; ++r) {
          for (int k = 0; k < m; ++k) sub[static_cast<Eigen::Index>(r) * m + k] += (ex[k] * ey[r]).real();
        }
      }
    }
  }
  buffer_.array() += sub.array() - sub.mean();
}

void InfinitePhaseScreen::reset(std::uint64_t seed) {
  rng_ = Rng(seed);
  time_s_ = 0.0;
  whole_x_ = whole_y_ = 0;
  frac_x_ = frac_y_ = 0.0;
  extruded_ = 0;
  fft_screen();
}

void InfinitePhaseScreen::extrude(int axis, int direction) {
  const int m = size_;
  double* buf = buffer_.data();
  const auto at = [m](int r, int c) { return static_cast<Eigen::Index>(r) * m + c; };
  // Drop the trailing line; the new line is at the leading edge.
  if (axis == 0) {
    for (int r = 0; r < m; ++r) {
      if (direction > 0) {
        std::memmove(buf + at(r, 0), buf + at(r, 1), sizeof(double) * (m - 1));
      } else {
        std::memmove(buf + at(r, 1), buf + at(r, 0), sizeof(double) * (m - 1));
      }
    }
  } else if (direction > 0) {
    std::memmove(buf, buf + m, sizeof(double) * m * (m - 1));
  } else {
    std::memmove(buf + m, buf, sizeof(double) * m * (m - 1));
  }
  // Gather the stencil: (distance d behind the new line, index j along it).
  const auto index = [&](int d, int j) -> Eigen::Index {
    const int behind = direction > 0 ? m - 1 - d : d;
    return axis == 0 ? at(j, behind) : at(behind, j);
  };
  for (std::size_t p = 0; p < stencil_.size(); ++p) {
    z_[static_cast<Eigen::Index>(p)] = buf[index(stencil_[p].first, stencil_[p].second)];
  }
  for (int i = 0; i < m; ++i) w_[i] = standard_normal(rng_);
  line_.noalias() = a_ * z_;
  line_.noalias() += b_ * w_;
  for (int i = 0; i < m; ++i) buf[index(0, i)] = line_[i];
  ++extruded_;
}

bool InfinitePhaseScreen::advance_to(double t_s) {
  const double px = params_.velocity_x_mps * t_s / params_.delta_m;
  const double py = params_.velocity_y_mps * t_s / params_.delta_m;
  const auto steps_x = static_cast<std::int64_t>(std::floor(px)) - whole_x_;
  const auto steps_y = static_cast<std::int64_t>(std::floor(py)) - whole_y_;
  if (steps_x > 1 || steps_x < -1 || steps_y > 1 || steps_y < -1) return false;
  if (steps_x != 0) extrude(0, static_cast<int>(steps_x));
  if (steps_y != 0) extrude(1, static_cast<int>(steps_y));
  whole_x_ += steps_x;
  whole_y_ += steps_y;
  frac_x_ = px - static_cast<double>(whole_x_);
  frac_y_ = py - static_cast<double>(whole_y_);
  time_s_ = t_s;
  return true;
}

namespace {

// Keys cubic-convolution weights (a = -0.5) for the samples at -1, 0, 1, 2 around a fraction t in [0, 1).
void keys_weights(double t, double w[4]) {
  const double t2 = t * t, t3 = t2 * t;
  w[0] = -0.5 * t3 + t2 - 0.5 * t;
  w[1] = 1.5 * t3 - 2.5 * t2 + 1.0;
  w[2] = -1.5 * t3 + 2.0 * t2 + 0.5 * t;
  w[3] = 0.5 * t3 - 0.5 * t2;
}

}  // namespace

void InfinitePhaseScreen::add_phase(double scale, Eigen::Ref<Eigen::VectorXd> out) {
  const int n = params_.samples, m = size_;
  const double* buf = buffer_.data();
  double* tmp = interp_.data();
  double wx[4], wy[4];
  keys_weights(frac_x_, wx);
  keys_weights(frac_y_, wy);
  // Along x for buffer rows 1 .. N + 3: pupil column ix reads buffer columns ix + 1 .. ix + 4.
  for (int r = 0; r < n + 3; ++r) {
    const double* row = buf + static_cast<Eigen::Index>(r + 1) * m + 1;
    double* t = tmp + static_cast<Eigen::Index>(r) * n;
    for (int ix = 0; ix < n; ++ix) {
      t[ix] = wx[0] * row[ix] + wx[1] * row[ix + 1] + wx[2] * row[ix + 2] + wx[3] * row[ix + 3];
    }
  }
  // Along y: pupil row iy reads work rows iy .. iy + 3.
  for (int iy = 0; iy < n; ++iy) {
    const double* t0 = tmp + static_cast<Eigen::Index>(iy) * n;
    double* o = out.data() + static_cast<Eigen::Index>(iy) * n;
    for (int ix = 0; ix < n; ++ix) {
      o[ix] += scale * (wy[0] * t0[ix] + wy[1] * t0[ix + n] + wy[2] * t0[ix + 2 * n] + wy[3] * t0[ix + 3 * n]);
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// The stack of layers.

Atmosphere::Atmosphere(int samples, double delta_m, double r0_m, double outer_scale_m,
                       const std::vector<LayerParams>& layers, double frame_s)
    : frame_s_(frame_s) {
  if (!(r0_m > 0.0)) fail("atmosphere: key 'atmosphere.r0_m' = {} must be positive", r0_m);
  if (!(outer_scale_m > 0.0)) fail("atmosphere: key 'atmosphere.outer_scale_m' = {} must be positive", outer_scale_m);
  if (layers.empty()) fail("atmosphere: no [[atmosphere.layer]] given");
  double total = 0.0;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    if (!(layers[i].cn2_weight >= 0.0)) {
      fail("atmosphere: key 'atmosphere.layer.{}.cn2_weight' = {} must not be negative", i, layers[i].cn2_weight);
    }
    total += layers[i].cn2_weight;
  }
  if (!(total > 0.0)) fail("atmosphere: the layers' cn2_weight sum to {}, not a positive number", total);
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const LayerParams& layer = layers[i];
    const double angle = layer.direction_deg * std::numbers::pi / 180.0;
    PhaseScreenParams p;
    p.samples = samples;
    p.delta_m = delta_m;
    p.outer_scale_m = outer_scale_m;
    p.velocity_x_mps = layer.velocity_mps * std::cos(angle);
    p.velocity_y_mps = layer.velocity_mps * std::sin(angle);
    const double per_frame = std::max(std::abs(p.velocity_x_mps), std::abs(p.velocity_y_mps)) * frame_s / delta_m;
    if (per_frame > 1.0) {
      fail("atmosphere: key 'atmosphere.layer.{}.velocity_mps' = {} moves the screen {:.3g} pixels per frame; the "
           "screen extends by at most one pixel per frame per axis (at most {:.4g} m/s here)",
           i, layer.velocity_mps, per_frame, delta_m / frame_s);
    }
    if (layer.cn2_weight == 0.0) continue;
    p.r0_m = r0_m * std::pow(layer.cn2_weight / total, -3.0 / 5.0);
    screens_.emplace_back(p);
  }
}

void Atmosphere::reset(std::uint64_t seed) {
  const RandomStreams streams(seed);
  for (std::size_t i = 0; i < screens_.size(); ++i) screens_[i].reset(streams.derive("atmosphere", i));
}

void Atmosphere::phase(std::int64_t frame, Eigen::Ref<Eigen::VectorXd> out) {
  out.setZero();
  for (auto& screen : screens_) {
    screen.advance_to(static_cast<double>(frame) * frame_s_);
    screen.add_phase(1.0, out);
  }
}

}  // namespace aorl::disturbance
