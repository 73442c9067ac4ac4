#pragma once
// The scenario's [bench] table: how aorl talks to a lab bench through ImageStreamIO streams, and what the bench
// emulator models (the paper's SLM bench, section 4.1). Every key has a documented default (`aorl bench-emulator
// --keys`, docs/lab.md); an unknown key, a wrong type or an out-of-range value is an aorl::Error naming the key.
//
// Units: tip/tilt in lambda/D of PSF shift; the command stream carries the corrector position in "SLM units" where 1
// is the steepest ramp that fits the gray-level window across the pupil (the paper's gradient coefficient).

#include <string>

#include "aorl/config/scenario.hpp"

namespace aorl::lab {

/// Stream names; "{prefix}" is replaced by the --bench prefix.
struct BenchStreamNames {
  std::string cog = "{prefix}cog";      ///< Measured centre of gravity (x, y), written by the bench.
  std::string command = "{prefix}cmd";  ///< Corrector position (x, y), written by aorl; may be a cacao dmXXdispYY.
  std::string truth = "{prefix}truth";  ///< The emulator's true disturbance and residual per frame (optional).
  std::string reset = "{prefix}reset";  ///< Episode requests [request id, seed] to the emulator (optional).
  std::string image = "{prefix}img";    ///< Camera image, written by the emulator when bench.camera.image is set.
};

/// The spatial light modulator, used as both disturbance generator and corrector (paper section 4.1).
struct SlmParams {
  int pupil_pixels = 200;           ///< Pupil diameter on the SLM, pixels.
  int levels = 256;                 ///< Gray levels (8-bit control).
  int window_min = 25;              ///< Lowest gray level used.
  int window_max = 225;             ///< Highest gray level used.
  double range_lambda_d = 0.1;      ///< PSF shift of the steepest ramp inside the window (1 SLM unit), lambda/D.
  double nonlinearity = 0.05;       ///< Cubic bend of the phase response inside the window (0 = linear).
  double saturation_levels = 12.0;  ///< Outside the window the response flattens within about this many levels.
  double response = 1.0;            ///< Fraction of a change the liquid crystal completes in one frame (1 = at once).
};

/// The loop delay of the bench: a command computed from frame t is first seen in frame t + d.
struct DelayParams {
  int min_frames = 2;               ///< Shortest delay d, frames.
  int max_frames = 3;               ///< Longest delay d, frames; each command draws d uniformly in [min, max].
  double dwell_frames = 1.0;        ///< Mean commands a drawn d holds (1 = every command draws; VaryingDelay).
};

/// The camera.
struct CameraParams {
  bool image = false;               ///< Also write a camera image stream (the PSF core, for display only).
  int image_pixels = 16;            ///< Image side, pixels.
  int pixels_per_lambda_d = 4;      ///< Image sampling, pixels per lambda/D.
  double read_noise = 0.01;         ///< Gaussian noise per image pixel, in units of the PSF peak.
};

/// Everything under [bench].
struct BenchParams {
  BenchStreamNames streams;
  double timeout_s = 1.0;           ///< A frame not received within this is a timeout (the bench stalls), s.
  double connect_timeout_s = 10.0;  ///< How long the environment waits for the bench's streams to appear, s.
  double max_outage_s = 0.0;        ///< Give up waiting for a stalled bench after this (the episode ends); 0 = never.
  int settle_frames = 4;            ///< Frames with the corrector at zero before each episode starts.
  double command_lambda_d_per_unit = 0.0;  ///< PSF shift per command-stream unit, lambda/D; 0 = slm.range_lambda_d.
  double cog_lambda_d_per_unit = 1.0;      ///< lambda/D per COG-stream unit (e.g. the pixel scale of a camera).
  std::string telemetry_dir;        ///< Write every episode's telemetry as FITS here; empty = no recording.
  bool zero_on_close = true;        ///< Set the corrector to zero when the environment closes normally.
  SlmParams slm;
  DelayParams delay;
  CameraParams camera;

  /// The command scale actually used: command_lambda_d_per_unit, or slm.range_lambda_d if that is 0.
  double command_scale() const {
    return command_lambda_d_per_unit > 0.0 ? command_lambda_d_per_unit : slm.range_lambda_d;
  }
};

/// Reads the [bench] table of `scenario.extra_toml` (defaults when absent); throws aorl::Error naming the key.
BenchParams parse_bench_params(const config::Scenario& scenario);

/// The [bench] table as TOML (every key, defaults included).
std::string bench_params_toml(const BenchParams& params);

/// One line per key: "bench.key = default  # doc".
std::string describe_bench_keys();

/// Replaces "{prefix}" in a stream-name pattern.
std::string stream_name(const std::string& pattern, const std::string& prefix);

}  // namespace aorl::lab
