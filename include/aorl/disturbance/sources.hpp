#pragma once
// The disturbance sources of the paper and beyond: sinusoidal vibrations, a temporal power law, the paper's varying
// vibration, and replay of recorded telemetry. All values are tip/tilt in lambda/D; axis 0 is x, axis 1 is y.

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

/// A sinusoidal vibration (paper section 3.1).
class Vibration final : public Source {
 public:
  explicit Vibration(const VibrationParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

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
/// realization has exactly the requested RMS about zero. The series is periodic with the episode length.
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

class VaryingVibration final : public Source {
 public:
  explicit VaryingVibration(const VaryingVibrationParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

  double amplitude() const { return amplitude_; }
  double frequency_hz() const { return frequency_hz_; }

 private:
  void redraw();
  VaryingVibrationParams params_;
  Rng rng_;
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

/// Reads a tip/tilt recording (n frames x 2 columns x, y) from CSV or FITS; throws aorl::Error naming the file.
Eigen::MatrixXd read_tiptilt_series(const std::filesystem::path& file);

class Replay final : public Source {
 public:
  explicit Replay(const ReplayParams& params);
  void reset(Rng& rng, std::size_t n_frames, double rate_hz) override;
  /// Frames beyond the end of the recording wrap around.
  void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) override;
  std::string describe() const override;

  const Eigen::MatrixXd& data() const { return data_; }

 private:
  ReplayParams params_;
  Eigen::MatrixXd data_;  // n x 2, already scaled, lambda/D
  std::size_t offset_ = 0;
};

}  // namespace aorl::disturbance
