#include "aorl/optics/aperture.hpp"

#include <cmath>
#include <numbers>

#include "aorl/core/error.hpp"
#include "aorl/optics/mft.hpp"

namespace aorl::optics {

bool inside_pupil(const TelescopeParams& params, double x_m, double y_m) {
  const double r2 = x_m * x_m + y_m * y_m;
  const double radius = 0.5 * params.diameter_m;
  if (r2 > radius * radius) return false;
  const double inner = 0.5 * params.obstruction_ratio * params.diameter_m;
  if (params.obstruction_ratio > 0.0 && r2 < inner * inner) return false;
  // A spider arm is the half-strip from the centre along its direction, of full width w.
  for (int k = 0; k < params.spiders; ++k) {
    const double angle =
        params.spider_angle_deg * std::numbers::pi / 180.0 + 2.0 * std::numbers::pi * k / params.spiders;
    const double along = x_m * std::cos(angle) + y_m * std::sin(angle);
    const double across = -x_m * std::sin(angle) + y_m * std::cos(angle);
    if (along >= 0.0 && std::abs(across) <= 0.5 * params.spider_width_m) return false;
  }
  return true;
}

Eigen::VectorXd telescope_aperture(const TelescopeParams& params) {
  const int n = params.pupil_samples;
  if (n < 2) fail("telescope: pupil_samples = {} must be at least 2", n);
  if (!(params.diameter_m > 0.0)) fail("telescope: diameter_m = {} must be positive", params.diameter_m);
  if (!(params.obstruction_ratio >= 0.0 && params.obstruction_ratio < 1.0)) {
    fail("telescope: obstruction_ratio = {} must be in [0, 1)", params.obstruction_ratio);
  }
  if (params.spiders < 0) fail("telescope: spiders = {} must not be negative", params.spiders);
  if (params.supersampling < 1) fail("telescope: supersampling = {} must be at least 1", params.supersampling);
  const Eigen::VectorXd axis = pupil_axis(n, params.diameter_m);
  const double dx = params.diameter_m / n;
  const int s = params.supersampling;
  Eigen::VectorXd aperture(static_cast<Eigen::Index>(n) * n);
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix) {
      int inside = 0;
      for (int sy = 0; sy < s; ++sy) {
        const double y = axis[iy] + ((sy + 0.5) / s - 0.5) * dx;
        for (int sx = 0; sx < s; ++sx) {
          inside += inside_pupil(params, axis[ix] + ((sx + 0.5) / s - 0.5) * dx, y) ? 1 : 0;
        }
      }
      aperture[static_cast<Eigen::Index>(iy) * n + ix] = static_cast<double>(inside) / (s * s);
    }
  }
  return aperture;
}

std::pair<int, int> noll_to_zernike(int noll) {
  if (noll < 1) fail("noll_to_zernike: Noll index {} must be at least 1", noll);
  const int n = static_cast<int>(std::sqrt(2.0 * noll - 1.0) + 0.5) - 1;
  int m = 0;
  if (n % 2 != 0) {
    m = 2 * ((2 * (noll + 1) - n * (n + 1)) / 4) - 1;
  } else {
    m = 2 * ((2 * noll + 1 - n * (n + 1)) / 4);
  }
  return {n, noll % 2 == 0 ? m : -m};
}

namespace {

double factorial(int k) { return std::tgamma(k + 1.0); }

// R_n^|m|(rho) by its finite sum.
double zernike_radial(int n, int m, double rho) {
  m = std::abs(m);
  double sum = 0.0;
  for (int k = 0; k <= (n - m) / 2; ++k) {
    const double c = (k % 2 == 0 ? 1.0 : -1.0) * factorial(n - k) /
                     (factorial(k) * factorial((n + m) / 2 - k) * factorial((n - m) / 2 - k));
    sum += c * std::pow(rho, n - 2 * k);
  }
  return sum;
}

}  // namespace

double zernike(int noll, double rho, double theta) {
  if (rho >= 1.0) return 0.0;
  const auto [n, m] = noll_to_zernike(noll);
  const double radial = std::sqrt(n + 1.0) * zernike_radial(n, m, rho);
  if (m == 0) return radial;
  return m > 0 ? std::sqrt(2.0) * radial * std::cos(m * theta) : std::sqrt(2.0) * radial * std::sin(-m * theta);
}

Eigen::MatrixXd zernike_basis(int num_modes, int first_noll, double diameter_m, int samples) {
  if (num_modes < 1 || first_noll < 1) {
    fail("zernike_basis: num_modes = {} and first_noll = {} must be at least 1", num_modes, first_noll);
  }
  const Eigen::VectorXd axis = pupil_axis(samples, diameter_m);
  Eigen::MatrixXd basis(static_cast<Eigen::Index>(samples) * samples, num_modes);
  for (int iy = 0; iy < samples; ++iy) {
    for (int ix = 0; ix < samples; ++ix) {
      const double rho = 2.0 * std::hypot(axis[ix], axis[iy]) / diameter_m;
      const double theta = std::atan2(axis[iy], axis[ix]);
      for (int j = 0; j < num_modes; ++j) {
        basis(static_cast<Eigen::Index>(iy) * samples + ix, j) = zernike(first_noll + j, rho, theta);
      }
    }
  }
  return basis;
}

}  // namespace aorl::optics
