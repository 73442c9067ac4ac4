#pragma once
// Residual statistics: RMS, Welch power spectral densities, and the integrator's rejection transfer function.

#include <complex>
#include <vector>

#include <Eigen/Core>

namespace aorl::stats {

/// RMS of a residual series (rows = frames, columns = axes), lambda/D.
struct Rms {
  double total = 0.0;               ///< sqrt(<x^2 + y^2 + ...>), the paper's RMS centre deviation.
  Eigen::VectorXd per_axis;         ///< sqrt(<x^2>), sqrt(<y^2>), ...
};

/// RMS about zero (not about the mean: a static offset is an error too), in the series' units. Throws aorl::Error for a
/// series without frames.
Rms rms(const Eigen::Ref<const Eigen::MatrixXd>& series);

/// A one-sided power spectral density.
struct Psd {
  Eigen::VectorXd frequency_hz;   ///< 0 .. rate/2, Hz.
  Eigen::MatrixXd power;          ///< One column per input column, units^2 / Hz.
};

/// Welch's method: segments of `segment_length` samples (default: min(n, 1024)), Hann window, 50% overlap, one-sided,
/// scaled so that the integral of the PSD over frequency (sum * df) equals the variance of the (mean-removed) input.
/// The conventions are those of scipy.signal.welch's defaults: the periodic Hann window w_i = 0.5 - 0.5 cos(2 pi i /
/// L), each segment's mean removed (detrend "constant"), density scaling 1 / (rate sum w^2), every bin but DC and (for
/// even L) Nyquist doubled, segments averaged; samples after the last whole segment are not used. `rate_hz` is in Hz,
/// the frequencies are j rate / L for j = 0 .. L/2. Throws aorl::Error if the series is shorter than the segment.
Psd welch_psd(const Eigen::Ref<const Eigen::MatrixXd>& series, double rate_hz, int segment_length = 0);

/// Rejection transfer function of the integrator DM_t = DM_{t-1} + g o_{t-lag} (with o = d - DM):
/// E(z) = (1 - z^-1) / (1 - z^-1 + g z^-lag) evaluated at z = exp(i 2 pi f / rate). Returns the complex value.
std::complex<double> integrator_rejection(double frequency_hz, double gain, int lag_frames, double rate_hz);

/// The integrator's stability limit 2 sin(pi / (2 (2 lag - 1))) for the loop above.
double integrator_gain_limit(int lag_frames);

}  // namespace aorl::stats
