#pragma once
// Units used throughout aorl.
//
// - Tip/tilt in the focal plane (disturbances, residuals, observations) is in lambda/D: a tilt of a lambda/D moves the
//   PSF by a lambda/D and is the pupil phase ramp phi(x, y) = 2 pi (a_x x + a_y y) / D.
// - Corrector commands (actions, the corrector position) are in radians RMS of the Noll-normalised Zernike tip/tilt
//   modes Z2 = 2 (2x/D) and Z3 = 2 (2y/D) over the pupil of diameter D. A coefficient c rad RMS is the phase ramp
//   2 c (2 x / D), so it moves the PSF by c * 2/pi lambda/D; conversely a lambda/D of tilt is pi/2 rad RMS.
// - Time is in loop frames (iterations) or seconds; frequencies in Hz.

#include <numbers>

namespace aorl::units {

/// Radians RMS of Noll Zernike tip/tilt per lambda/D of PSF displacement (pi/2).
inline constexpr double kRadPerLambdaD = std::numbers::pi / 2.0;

/// Converts a corrector coefficient in rad RMS to the PSF displacement it causes, in lambda/D.
constexpr double rad_to_lambda_d(double rad) { return rad / kRadPerLambdaD; }

/// Converts a PSF displacement in lambda/D to the corrector coefficient that produces it, in rad RMS.
constexpr double lambda_d_to_rad(double lambda_d) { return lambda_d * kRadPerLambdaD; }

}  // namespace aorl::units
