#pragma once
// The physics of the paper's lab bench (section 4.1), without any streams: one spatial light modulator (SLM) shows
// the disturbance minus the correction as a phase ramp of 8-bit gray levels, a camera measures the centre of gravity
// of the PSF, and commands reach the SLM after a delay that varies between 2 and 3 frames.
//
// Frame k, in order:
//   1. a command read at the start of frame k (computed by the controller from frame k - 1) is queued for display
//      from frame k - 1 + d, d drawn uniformly in [delay.min_frames, delay.max_frames] ("bench_delay" stream),
//      anew for every command or, with delay.dwell_frames = M > 1, kept for M commands on average (VaryingDelay);
//   2. the SLM displays the newest command whose time has come, C_k (lambda/D), and the disturbance d_k (lambda/D):
//      the target ramp coefficient is w = (d_k - C_k) / range (1 = the steepest ramp inside the gray-level window);
//      the liquid crystal moves a fraction `response` of the way to it;
//   3. each SLM pixel takes the gray level round(mid + half * (w_x x + w_y y)) clipped to the window, with x, y in
//      [-1, 1] across the pupil, mid and half the window's centre and half-width; its phase is the response curve of
//      that level;
//   4. the PSF shift is the mean phase gradient over the pupil (the centre of gravity of a PSF follows the G-tilt),
//      computed from the two edge pixels of each pixel row (x) and column (y): s_k = range * G-tilt (lambda/D);
//   5. the camera reports o_k = s_k + n_k, n_k Gaussian of sensor.noise_rms per axis ("sensor_noise" stream).
// The disturbance draws from the same named streams as the simulation (loop::make_disturbance), so a seed gives the
// bench and the simulator the same disturbance realization.
//
// Not modelled: amplitude modulation and polarisation leakage of the SLM, phase wrapping, spatial crosstalk between
// pixels (fringing), camera pixels and photon noise in the centre of gravity, sub-frame timing.

#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "aorl/config/scenario.hpp"
#include "aorl/core/random.hpp"
#include "aorl/disturbance/source.hpp"
#include "aorl/lab/bench_config.hpp"

namespace aorl::lab {

/// The SLM's gray levels, window and phase response, and the PSF shift of a displayed ramp.
class SlmModel {
 public:
  explicit SlmModel(const SlmParams& params);

  /// Phase of gray level `level`, in units where the window's ends are -1 and +1: (u + e u^3) / (1 + e) inside the
  /// window (u the level's position in it, e the nonlinearity), flattening outside it.
  double phase(double level) const;

  /// The gray level of a pupil point at ramp value `w` (w_x x + w_y y), rounded and clipped to the window.
  int level(double w) const;

  /// PSF shift (lambda/D) of the ramp with coefficients (w_x, w_y) as the pixelated, quantized SLM shows it.
  /// `clipped` is set when some pupil pixel hit the window's edge. Does not allocate.
  Eigen::Vector2d shift_lambda_d(double w_x, double w_y, bool& clipped) const;

  /// The smallest ramp coefficient step that changes a gray level at the pupil edge (1 / half-width of the window).
  double coefficient_step() const { return 1.0 / half_; }

  const SlmParams& params() const { return params_; }

 private:
  SlmParams params_;
  double mid_ = 0.0;    // window centre, gray levels
  double half_ = 0.0;   // window half-width, gray levels
  // For each pixel row j: its centre y_j and the centre x of its right-most pupil pixel (the left-most is -x).
  Eigen::VectorXd row_y_;
  Eigen::VectorXd row_edge_;
  double edge_sum_ = 0.0;  // sum over rows of (x_right - x_left)
};

/// One emulated frame.
struct BenchFrame {
  std::uint64_t frame = 0;          ///< Frame index within the episode.
  Eigen::Vector2d disturbance{0, 0};  ///< d_k, lambda/D.
  Eigen::Vector2d correction{0, 0};   ///< C_k, the command displayed, lambda/D.
  Eigen::Vector2d shift{0, 0};        ///< s_k, the true residual PSF shift, lambda/D.
  Eigen::Vector2d observation{0, 0};  ///< o_k = s_k + noise, lambda/D.
  int delay_frames = 0;             ///< The delay drawn for the command queued at this frame (0 if none was new).
  bool clipped = false;             ///< The SLM ramp hit the window.
};

/// The bench's state: disturbance, command queue, liquid-crystal state and noise. Model (scenario, SlmModel) and
/// state are kept apart; reset() starts an episode, advance() makes one frame. advance() neither allocates nor throws.
class BenchPhysics {
 public:
  BenchPhysics(const config::Scenario& scenario, const BenchParams& params);

  /// Starts an episode: new disturbance realization, delay and noise streams from `seed`; the frame index returns to
  /// 0. The command queue and the liquid crystal keep their state (the SLM does not jump at an episode start).
  void reset(std::uint64_t seed);

  /// Makes frame k. `command_lambda_d` is the corrector position read at the start of the frame (lambda/D); `fresh`
  /// says whether it is a new command (it is then queued with a drawn delay; else the queue is left alone).
  const BenchFrame& advance(const Eigen::Vector2d& command_lambda_d, bool fresh);

  const BenchFrame& current() const { return frame_; }
  const SlmModel& slm() const { return slm_; }

 private:
  struct Pending {
    std::uint64_t due = 0;       // absolute frame from which it is displayed
    std::uint64_t issued = 0;    // order of issue
    Eigen::Vector2d value{0, 0};
    bool used = false;
  };

  config::Scenario scenario_;
  BenchParams params_;
  SlmModel slm_;
  disturbance::Sum disturbance_;
  VaryingDelay delay_;
  Rng noise_rng_;
  std::array<Pending, 32> pending_{};
  std::uint64_t absolute_frame_ = 0;  // frames since construction (the queue's clock)
  std::uint64_t issued_ = 0;
  std::uint64_t shown_issue_ = 0;
  Eigen::Vector2d shown_{0, 0};       // command on display, lambda/D
  Eigen::Vector2d lc_state_{0, 0};    // ramp coefficient the liquid crystal shows
  BenchFrame frame_;
  Eigen::VectorXd scratch_;
};

}  // namespace aorl::lab
