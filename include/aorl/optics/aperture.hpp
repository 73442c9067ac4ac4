#pragma once
// Telescope pupils and Zernike modes on a square pupil grid (hcipy's make_pupil_grid, make_circular_aperture,
// evaluate_supersampled and make_zernike_basis). Pupil fields are flat vectors with index iy * N + ix (x fastest),
// pixel centres x_i = (i - (N - 1) / 2) D / N as in optics::pupil_axis.

#include <utility>

#include <Eigen/Core>

namespace aorl::optics {

/// A telescope pupil: a disk with an optional central obstruction and spider arms.
struct TelescopeParams {
  double diameter_m = 8.0;          ///< Pupil diameter D, m.
  int pupil_samples = 64;           ///< N, pupil pixels across D.
  double obstruction_ratio = 0.0;   ///< Central obstruction diameter / D (0 = none).
  int spiders = 0;                  ///< Number of spider arms, equally spaced in angle (0 = none).
  double spider_width_m = 0.0;      ///< Full width of each spider arm, m.
  double spider_angle_deg = 0.0;    ///< Angle of the first arm from the +x axis, degrees.
  int supersampling = 4;            ///< Sub-samples per pixel and axis for the grey pupil (1 = binary, centres only).
};

/// True where the point (x, y) (m) is inside the clear pupil: x^2 + y^2 <= (D/2)^2, outside the obstruction and
/// outside the spider arms.
bool inside_pupil(const TelescopeParams& params, double x_m, double y_m);

/// The pupil transmission on the N x N grid: the mean of inside_pupil over s x s sub-samples per pixel at offsets
/// ((k + 0.5) / s - 0.5) dx (hcipy's evaluate_supersampled); s = 1 evaluates at pixel centres. Throws aorl::Error for
/// N < 2, D <= 0, an obstruction ratio outside [0, 1), spiders < 0 or s < 1.
Eigen::VectorXd telescope_aperture(const TelescopeParams& params);

/// Noll index j >= 1 -> (n, m) with hcipy's sign of m (even j: cos, m > 0; odd j: sin, m < 0).
std::pair<int, int> noll_to_zernike(int noll);

/// Value of the Noll-normalised Zernike Z_j at (rho, theta), rho = 2 r / D (0 for rho >= 1):
/// sqrt(n + 1) R_n^m(rho) x {1 if m = 0, sqrt(2) cos(m theta) if m > 0, sqrt(2) sin(|m| theta) if m < 0}.
double zernike(int noll, double rho, double theta);

/// The Zernike modes Noll first_noll .. first_noll + num_modes - 1 on the N x N grid of diameter D: a matrix with one
/// column per mode and one row per pixel (iy * N + ix), zero where 2 r >= D.
Eigen::MatrixXd zernike_basis(int num_modes, int first_noll, double diameter_m, int samples);

}  // namespace aorl::optics
