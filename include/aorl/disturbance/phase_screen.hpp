#pragma once
// Von Karman turbulence: the theory (structure function, covariance, power spectrum), an infinitely extending
// frozen-flow phase screen (hcipy's InfiniteAtmosphericLayer: an FFT screen with subharmonics at the start, then
// autoregressive extrusion of new rows and columns as the wind carries it, Assemat et al. 2006) and a stack of
// layers with Cn^2 weights. Phases are in rad at 500 nm, the wavelength of r0; they scale as 500 nm / lambda.
//
// Not modelled: scintillation (layers only add phase), the altitude of a layer (no anisoplanatism: every layer is
// seen by the one on-axis star), a wind that changes with time, and the boiling of a layer.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "aorl/core/random.hpp"

namespace aorl::disturbance {

/// The wavelength at which r0 is given and phases are returned, m.
inline constexpr double kTurbulenceWavelengthM = 500e-9;

/// The integrated Cn^2 of a Fried parameter r0 (m) at 500 nm: r0^(-5/3) / (0.423 k^2), m^(1/3).
double cn2_from_fried(double r0_m);

/// Von Karman phase structure function D(r) = <(phi(x + r) - phi(x))^2>, rad^2 at 500 nm (hcipy's formula).
double von_karman_structure_function(double r_m, double r0_m, double outer_scale_m);

/// Von Karman phase covariance B(r) = <phi(x + r) phi(x)>, rad^2 at 500 nm; D(r) = 2 (B(0) - B(r)).
double von_karman_covariance(double r_m, double r0_m, double outer_scale_m);

/// Von Karman phase power spectrum 0.0228956 r0^(-5/3) (k^2 + L0^-2)^(-11/6), rad^2 m^2, k in cycles/m.
double von_karman_psd(double k_cycles_per_m, double r0_m, double outer_scale_m);

/// One frozen-flow layer on an N x N pupil grid of pitch dx.
struct PhaseScreenParams {
  int samples = 64;                 ///< N, pupil pixels across.
  double delta_m = 0.125;           ///< Pixel pitch dx, m.
  double r0_m = 0.15;               ///< Fried parameter of this layer at 500 nm, m.
  double outer_scale_m = 25.0;      ///< Outer scale L0, m.
  double velocity_x_mps = 10.0;     ///< Wind, m/s: phi(x, t) = phi(x + v t, 0), the pattern moves towards -v.
  double velocity_y_mps = 0.0;
};

/// An infinitely extending frozen-flow phase screen.
///
/// The screen lives in a buffer of (N + 4)^2 pixels. The pupil samples it at a position that moves by v t / dx
/// pixels; each time that position crosses a whole pixel the buffer drops its trailing row or column and extrudes a
/// new one at the leading edge, X = A Z + B w: Z are stencil pixels (the two nearest lines and sub-sampled lines at
/// 4, 8, 16, ... pixels), w is white noise, A = C_xz C_zz^-1 and B B^T = C_xx - A C_zx from the von Karman
/// covariance, so the screen never repeats. The sub-pixel position is a separable cubic-convolution (Keys, a = -0.5)
/// interpolation, which is exact at whole pixels and smooths the screen slightly between them.
/// At most one pixel of motion per axis per advance(); set-up and reset() allocate, advance_to() and add_phase() do
/// not.
class InfinitePhaseScreen {
 public:
  /// Builds the extrusion matrices; throws aorl::Error for N < 4, dx <= 0, r0 <= 0 or L0 <= 0.
  explicit InfinitePhaseScreen(const PhaseScreenParams& params);

  const PhaseScreenParams& params() const { return params_; }

  /// A new independent screen (FFT with three levels of subharmonics) drawn from `seed`, at t = 0; the extrusion
  /// noise then continues from the same stream. The same seed replays the same screen and evolution.
  void reset(std::uint64_t seed);

  /// Moves the screen to time t_s (s, t_s >= the current time) and extrudes the lines it needs. Returns false
  /// (and moves nothing) if that would move more than one pixel per axis; the caller decides.
  bool advance_to(double t_s);

  /// Adds scale x the phase (rad at 500 nm) on the N x N pupil grid to `out` (flat, iy * N + ix).
  void add_phase(double scale, Eigen::Ref<Eigen::VectorXd> out);

  /// The whole buffer, row-major (M x M, M = N + 4), rad at 500 nm; the pupil pixel (iy, ix) at a whole-pixel
  /// position is buffer (iy + 2, ix + 2).
  const Eigen::VectorXd& buffer() const { return buffer_; }
  int buffer_size() const { return size_; }

  /// Lines extruded since reset (x and y together).
  std::int64_t extruded_lines() const { return extruded_; }

 private:
  void extrude(int axis, int direction);  // axis 0: a column, 1: a row; direction +1: at the high-index edge
  void fft_screen();

  PhaseScreenParams params_;
  int size_;  // M = N + 4
  Rng rng_;
  double time_s_ = 0.0;
  std::int64_t whole_x_ = 0, whole_y_ = 0;  // whole pixels shifted so far
  double frac_x_ = 0.0, frac_y_ = 0.0;       // sub-pixel position in [0, 1)
  std::int64_t extruded_ = 0;
  Eigen::VectorXd buffer_;                   // M x M, row-major
  // Stencil: (distance behind the new line, index along it) and the extrusion matrices.
  std::vector<std::pair<int, int>> stencil_;
  Eigen::MatrixXd a_;                        // M x s
  Eigen::MatrixXd b_;                        // M x M, lower triangular
  Eigen::VectorXd z_, w_, line_;             // work
  Eigen::VectorXd interp_;                   // (N + 3) x N row-major work for the interpolation
};

/// One layer of an atmosphere: its share of Cn^2, wind speed and direction.
struct LayerParams {
  double cn2_weight = 1.0;          ///< Relative Cn^2 weight; the weights are normalised to sum to 1.
  double velocity_mps = 10.0;       ///< Wind speed, m/s.
  double direction_deg = 0.0;       ///< Wind direction from +x towards +y, degrees (0: phi(x, t) = phi(x + v t)).
};

/// A stack of frozen-flow layers with Cn^2 weights: layer i has r0_i = r0 w_i^(-3/5), so the phase variances add up
/// to that of r0.
class Atmosphere {
 public:
  /// Throws aorl::Error naming the key for r0 <= 0, L0 <= 0, no layers, a negative or all-zero weight, or a wind of
  /// more than one pixel per frame ("atmosphere.layer.<i>.velocity_mps").
  Atmosphere(int samples, double delta_m, double r0_m, double outer_scale_m, const std::vector<LayerParams>& layers,
             double frame_s);

  /// New independent screens for every layer, layer i from the stream "atmosphere" / i of `seed`.
  void reset(std::uint64_t seed);

  /// Advances every layer to frame `frame` (time frame x frame_s) and writes the summed phase (rad at 500 nm).
  void phase(std::int64_t frame, Eigen::Ref<Eigen::VectorXd> out);

  std::size_t layers() const { return screens_.size(); }
  InfinitePhaseScreen& layer(std::size_t i) { return screens_[i]; }

 private:
  std::vector<InfinitePhaseScreen> screens_;
  double frame_s_;
};

}  // namespace aorl::disturbance
