#pragma once
// The arithmetic of one policy step on raw float32 buffers (an implementation detail of aorl::rt::Policy, public
// for its tests). The matrix products keep register blocks of rows in GCC generic vectors; the elementwise loops
// are plain loops that the compiler vectorizes. On x86-64 builds without -march flags the step is compiled three
// times, for 16-lane AVX-512 (x86-64-v4), 8-lane AVX2 + FMA (x86-64-v3) and 4-lane SSE2, and an ifunc picks the
// best for the running CPU once, when the program is loaded: a portable build runs about as fast as a native one.

#include <cstdint>

namespace aorl::rt::detail {

/// Read-only weights in the layouts the loops want; see Model for their meaning. Every array should start on a
/// 64-byte boundary (a misaligned AVX-512 load splits across cache lines), as the Policy arranges.
struct Network {
  int input = 0;          ///< I = observation_size + action_size.
  int lstm = 0;           ///< H.
  int fc = 0;             ///< F.
  int action = 0;         ///< A.
  std::uint32_t gate = 0;  ///< Gate value.
  const float* w = nullptr;           ///< [4H, I + H] column-major: column k multiplies (x', h)_k.
  int w_stride = 0;                   ///< Floats from one column of w to the next (>= 4H).
  const float* bias = nullptr;        ///< [4H].
  const float* fc_weight = nullptr;   ///< [F, H] column-major.
  int fc_stride = 0;                  ///< Floats from one column of fc_weight to the next (>= F).
  const float* fc_bias = nullptr;     ///< [F].
  const float* out_weight = nullptr;  ///< [A, F] row-major.
  const float* out_bias = nullptr;    ///< [A].
  const float* output_scale = nullptr;   ///< [A].
  const float* output_offset = nullptr;  ///< [A].
  const float* skip_weight = nullptr;    ///< [A, I] row-major, multiplies x' (the head of xh); null: no skip path.
};

/// Scratch buffers, sized by the Policy once.
struct Scratch {
  float* z = nullptr;  ///< [4H].
  float* y = nullptr;  ///< [F].
};

/// From xh = (x', h) [I + H] and c [H], computes c_next, h_next [H] and the command before clamping u [A] (with the
/// skip path's skip_weight x' added inside the output tanh). Returns
/// false if any pre-activation (z, y, u) is NaN or infinite; the outputs are then meaningless. State components
/// below 1e-30 in magnitude are set to zero (no subnormal arithmetic). Never allocates.
bool forward(const Network& net, const float* xh, const float* c, Scratch scratch, float* c_next, float* h_next,
             float* u) noexcept;

/// Which instructions forward() runs with on this CPU, e.g. "x86-64-v4 (AVX-512), chosen at load time".
const char* instruction_set() noexcept;

/// The tanh approximation used by forward() (a [13/6] rational function, as Eigen's fast float tanh), for tests:
/// within 1e-6 of tanh everywhere.
float tanh_approx(float x) noexcept;

}  // namespace aorl::rt::detail
