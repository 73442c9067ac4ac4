#pragma once
// The disturbance sources of the paper and beyond: sinusoidal vibrations, a temporal power law, the paper's varying
// vibration, and replay of recorded telemetry. All values are tip/tilt in lambda/D; axis 0 is x, axis 1 is y.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "aorl/disturbance/source.hpp"

namespace aorl::disturbance {

/// One sinusoid a sin(2 pi f t + phase) on one axis.
struct VibrationParams {
  int axis = 0;                       ///< 0 = x, 1 = y.
  double frequency_hz = 10.0;         ///< f, Hz.
  double amplitude = 1.0;             ///< a, peak, lambda/D.
  std::optional<double> phase_rad;    ///< Fixed phase, rad; absent = uniform random in [0, 2 pi) per episode.
};

/// A sinusoidal vibration (paper section 3.1): a sin(2 pi f k / rate + phase) at frame k, with a random phase drawn at
/// every reset unless the parameters fix it.
class Vibration final : public Source {
 public:
  explicit Vibration(const VibrationParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

  /// The phase of the current episode, rad.
  double phase_rad() const { return phase_rad_; }

 private:
  VibrationParams params_;
  double phase_rad_ = 0.0;
  double rate_hz_ = 1000.0;
};

/// A temporal power law: PSD proportional to f^index for f >= f_min, zero below, on each axis independently.
struct PowerLawParams {
  double index = -8.0 / 3.0;   ///< Power-law index of the temporal PSD.
  double f_min_hz = 2.0;       ///< Frequencies below this are removed, Hz.
  double rms = 1.0;            ///< RMS per axis of each realization, lambda/D.
  std::vector<int> axes{0, 1}; ///< Axes that receive an (independent) realization.
};

/// A new random power-law time series per episode, generated in the Fourier domain (random Gaussian complex
/// amplitudes with |X(f)|^2 proportional to f^index, inverse FFT) over the episode length, scaled so that each
/// realization has exactly the requested RMS about zero. The series is periodic with the episode length. The Fourier
/// amplitudes of every bin 1 .. n/2 are drawn whatever f_min is, so that changing f_min changes only the removed bins;
/// the Nyquist bin (even n) is real. The FFT is fastest for episode lengths with small prime factors.
class PowerLaw final : public Source {
 public:
  explicit PowerLaw(const PowerLawParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

  /// The current realization: one column per axis in params().axes, lambda/D.
  const Eigen::MatrixXd& series() const { return series_; }

 private:
  PowerLawParams params_;
  Eigen::MatrixXd series_;
};

/// The paper's varying vibration (section 4.3): one sinusoid whose amplitude and frequency are redrawn uniformly from
/// [amplitude_min, amplitude_max] and [frequency_min_hz, frequency_max_hz] every `redraw_every` frames (and at reset).
struct VaryingVibrationParams {
  int axis = 0;                    ///< 0 = x, 1 = y.
  double amplitude_min = 0.0;      ///< lambda/D.
  double amplitude_max = 1.0;      ///< lambda/D.
  double frequency_min_hz = 0.0;   ///< Hz.
  double frequency_max_hz = 1.8;   ///< Hz.
  int redraw_every = 500;          ///< Frames between redraws.
};

/// The varying vibration: in segment s (frames s K .. s K + K - 1, K = redraw_every) the value at frame k is
/// a_s sin(2 pi f_s (k - s K) / rate + phase_s), with a_s, f_s and a phase uniform in [0, 2 pi) drawn afresh for each
/// segment. Each segment's draws come from its own engine derived from one seed drawn at reset, so the value at frame k
/// depends only on the episode's stream and k, even when k jumps (forwards or backwards).
class VaryingVibration final : public Source {
 public:
  explicit VaryingVibration(const VaryingVibrationParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

  /// The amplitude of the current segment (the one of the last frame added), lambda/D.
  double amplitude() const { return amplitude_; }
  /// The frequency of the current segment, Hz.
  double frequency_hz() const { return frequency_hz_; }
  /// The phase of the current segment at its first frame, rad.
  double phase_rad() const { return phase_rad_; }

 private:
  void enter_segment(std::size_t segment);
  void redraw();
  VaryingVibrationParams params_;
  Rng rng_;
  std::uint64_t base_seed_ = 0;
  std::size_t segment_ = 0;
  double rate_hz_ = 1000.0;
  double amplitude_ = 0.0;
  double frequency_hz_ = 0.0;
  double phase_rad_ = 0.0;
  std::size_t segment_start_ = 0;
};

/// Replay of a recorded tip/tilt series from a file, multiplied by `scale` to give lambda/D.
struct ReplayParams {
  std::filesystem::path file;   ///< CSV (header t_s,x,y or any header with columns x and y) or FITS (2 x n or n x 2).
  double scale = 1.0;           ///< Multiplies the file's values to give lambda/D.
  bool remove_mean = true;      ///< Subtract the mean of each axis.
  bool random_start = true;     ///< Start each episode at a random offset into the recording (else at 0).
};

/// Reads a tip/tilt recording (n frames x 2 columns x, y, in the file's units) from CSV or FITS; throws aorl::Error
/// naming the file.
/// - CSV (any name not ending in .fits, .fit, .fts, optionally .gz): lines starting with '#' and blank lines are
///   skipped; the first line is a header (if every field of it is a number it is data and there is no header). The
///   columns named x and y (any case) are read, or else the last two columns that hold numbers on the first data line.
///   Errors give the line number and the offending text.
/// - FITS: the first table extension's columns x and y (any case), or else its last two numeric columns; without a
///   table, a primary image of n x 2 (NAXIS1 = 2) or 2 x n (NAXIS2 = 2) values.
/// Non-finite values are errors. A time column (t_s, time_s, t or time, any case; seconds) must increase strictly,
/// without gaps (a step above 1.5 times the mean step).
Eigen::MatrixXd read_tiptilt_series(const std::filesystem::path& file);

/// A tip/tilt recording with its times.
struct TiptiltRecording {
  Eigen::MatrixXd xy;   ///< n frames x 2 (x, y), the file's units.
  Eigen::VectorXd t_s;  ///< The time column, s; empty when the file has none.
};

/// read_tiptilt_series() with the time column.
TiptiltRecording read_tiptilt_recording(const std::filesystem::path& file);

/// Replays a recording at one sample per frame. A recording with a time column must be at the loop rate: reset()
/// throws aorl::Error, before the first frame, when its mean step differs from 1 / rate_hz by more than
/// kRateTolerance (relative). The file is read once, by the constructor, and needs at least 2 frames.
class Replay final : public Source {
 public:
  /// Largest relative difference between the recording's mean time step and the loop period.
  static constexpr double kRateTolerance = 1e-3;

  explicit Replay(const ReplayParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  /// Frames beyond the end of the recording wrap around.
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

  /// The recording as replayed (scaled, mean removed if asked): n frames x 2 (x, y), lambda/D.
  const Eigen::MatrixXd& data() const { return data_; }
  /// The frame of the recording replayed at episode frame 0.
  std::size_t offset() const { return offset_; }

 private:
  ReplayParams params_;
  Eigen::MatrixXd data_;  // n x 2, already scaled, lambda/D
  double interval_s_ = 0.0;  // the mean step of the time column, s; 0 without one
  std::size_t offset_ = 0;
};

}  // namespace aorl::disturbance
