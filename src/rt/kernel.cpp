#include "aorl/rt/kernel.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <type_traits>

// Dispatch where it is safe and useful: x86-64 ELF builds with GCC that do not already target AVX2. The kernel is
// then compiled for x86-64-v4, x86-64-v3 and the baseline, and an ifunc picks one when the program is loaded.
// Define AORL_RT_NO_DISPATCH to compile one version for the build's target only (the same floating-point results
// on every CPU, at that target's speed).
#if defined(__x86_64__) && defined(__ELF__) && defined(__GNUC__) && !defined(__clang__) && !defined(__AVX2__) && \
    !defined(AORL_RT_NO_DISPATCH)
#define AORL_RT_DISPATCH 1
#endif

namespace aorl::rt::detail {

namespace {

// The generic vectors below never cross a non-inlined call, so GCC's note that their ABI depends on AVX-512 is moot.
#pragma GCC diagnostic ignored "-Wpsabi"

// W floats as one GCC/Clang generic vector; W is the width of the target's registers (16 AVX-512, 8 AVX2, 4 SSE2).
template <int W>
struct Lanes {
  typedef float Vec __attribute__((vector_size(4 * W)));
};

// Unaligned load and store of a vector.
template <typename T>
[[gnu::always_inline]] inline T load(const float* p) {
  T v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

template <typename T>
[[gnu::always_inline]] inline void store(float* p, const T& v) {
  std::memcpy(p, &v, sizeof(v));
}

// The elementwise functions use selects rather than branches. The file is compiled with -fno-trapping-math
// (CMakeLists.txt): without it GCC does not if-convert, and so does not vectorize, SSE2 loops where a select
// precedes a division.

// tanh as the odd [13/6] rational minimax approximation of Eigen's generic_fast_tanh_float (for |x| < 4e-4, where
// Eigen returns x, this gives 0.99999987 x). A NaN fails both comparisons and propagates.
[[gnu::always_inline]] inline float tanh_f(float x) {
  constexpr float kClamp = 7.90531110763549805f;  // beyond it the rational function would exceed 1
  float xc = x < -kClamp ? -kClamp : x;
  xc = xc > kClamp ? kClamp : xc;
  const float x2 = xc * xc;
  float p = -2.76076847742355e-16f;
  p = p * x2 + 2.00018790482477e-13f;
  p = p * x2 - 8.60467152213735e-11f;
  p = p * x2 + 5.12229709037114e-08f;
  p = p * x2 + 1.48572235717979e-05f;
  p = p * x2 + 6.37261928875436e-04f;
  p = p * x2 + 4.89352455891786e-03f;
  float q = 1.19825839466702e-06f;
  q = q * x2 + 1.18534705686654e-04f;
  q = q * x2 + 2.26843463243900e-03f;
  q = q * x2 + 4.89352518554385e-03f;
  return xc * p / q;
}

// x, with |x| < 1e-30 set to zero (see the cell update).
[[gnu::always_inline]] inline float flush_tiny(float x) { return (x < 1e-30f) & (x > -1e-30f) ? 0.0f : x; }

// clip(x, 0, 1); a NaN propagates.
[[gnu::always_inline]] inline float clip01(float x) {
  const float lo = x < 0.0f ? 0.0f : x;
  return lo > 1.0f ? 1.0f : lo;
}

// The elementwise functions as function objects.
struct KerasHardSigmoid {
  [[gnu::always_inline]] float operator()(float x) const { return clip01(0.2f * x + 0.5f); }
};
struct TorchHardSigmoid {
  [[gnu::always_inline]] float operator()(float x) const { return clip01(x * (1.0f / 6.0f) + 0.5f); }
};
struct Sigmoid {  // (1 + tanh(x / 2)) / 2
  [[gnu::always_inline]] float operator()(float x) const { return 0.5f + 0.5f * tanh_f(0.5f * x); }
};
struct Relu {
  [[gnu::always_inline]] float operator()(float x) const { return x < 0.0f ? 0.0f : x; }
};

// v[k] = f(v[k]) for k < n: a plain loop, which each target's vectorizer handles (generic vectors would not do:
// GCC lowers their comparisons and selects element by element inside functions with a target attribute).
template <typename F>
[[gnu::always_inline]] inline void apply(float* __restrict v, int n, F f) {
  for (int k = 0; k < n; ++k) v[k] = f(v[k]);
}

// z[r] = b[r] + sum_k w[k stride + r] x[k] for the row blocks of NV W rows from r0 on (column-major w): NV accumulator
// registers stay live over all columns, so w is read once and z written once. Returns the first row not done.
template <int W, int NV>
[[gnu::always_inline]] inline int gemv_blocks(int r0, int rows, int cols, int stride, const float* __restrict w,
                                              const float* __restrict x, const float* __restrict b,
                                              float* __restrict z) {
  using Vec = typename Lanes<W>::Vec;
  constexpr int kRows = W * NV;
  for (; r0 + kRows <= rows; r0 += kRows) {
    Vec acc[NV];
    for (int v = 0; v < NV; ++v) acc[v] = load<Vec>(b + r0 + W * v);
    const float* __restrict col = w + r0;
    for (int k = 0; k < cols; ++k, col += stride) {
      const float xk = x[k];
      for (int v = 0; v < NV; ++v) acc[v] += load<Vec>(col + W * v) * xk;
    }
    for (int v = 0; v < NV; ++v) store<Vec>(z + r0 + W * v, acc[v]);
  }
  return r0;
}

// z = b + w x for a column-major [rows, cols] w with column stride `stride`: blocks of 8, 4 and 1 registers of
// rows, then single rows.
template <int W>
[[gnu::always_inline]] inline void gemv(int rows, int cols, int stride, const float* __restrict w,
                                        const float* __restrict x, const float* __restrict b, float* __restrict z) {
  int r = gemv_blocks<W, 8>(0, rows, cols, stride, w, x, b, z);
  r = gemv_blocks<W, 4>(r, rows, cols, stride, w, x, b, z);
  r = gemv_blocks<W, 1>(r, rows, cols, stride, w, x, b, z);
  for (; r < rows; ++r) {
    float s = b[r];
    for (int k = 0; k < cols; ++k) s += w[static_cast<std::ptrdiff_t>(k) * stride + r] * x[k];
    z[r] = s;
  }
}

// 1 if v is NaN or infinite (all exponent bits set), as an integer so that OR-reductions vectorize.
[[gnu::always_inline]] inline std::uint32_t non_finite(float v) {
  return static_cast<std::uint32_t>((std::bit_cast<std::uint32_t>(v) & 0x7f800000u) == 0x7f800000u);
}

// s + row . v over n components, in kLanes partial sums (which vectorize without reassociating floating-point sums)
// added to s in a fixed order, then the remainder.
[[gnu::always_inline]] inline float dot_from(float s, const float* __restrict row, const float* __restrict v, int n) {
  constexpr int kLanes = 16;
  float partial[kLanes] = {};
  int k = 0;
  for (; k + kLanes <= n; k += kLanes) {
    for (int l = 0; l < kLanes; ++l) partial[l] += row[k + l] * v[k + l];
  }
  for (int l = 0; l < kLanes; ++l) s += partial[l];
  for (; k < n; ++k) s += row[k] * v[k];
  return s;
}

// The step for registers of W lanes (see forward() in kernel.hpp).
template <int W>
[[gnu::always_inline]] inline bool forward_impl(const Network& net, const float* __restrict xh,
                                                const float* __restrict c, Scratch scratch, float* __restrict c_next,
                                                float* __restrict h_next, float* __restrict u) {
  const int I = net.input, H = net.lstm, F = net.fc, A = net.action;
  const int rows = 4 * H;
  float* __restrict z = scratch.z;
  float* __restrict y = scratch.y;
  std::uint32_t bad = 0;

  // z = b + [W U] (x', h).
  gemv<W>(rows, I + H, net.w_stride, net.w, xh, net.bias, z);
  for (int r = 0; r < rows; ++r) bad |= non_finite(z[r]);

  // Gates i, f, o (rows 0 .. 3H): z <- gate(z).
  const int gates = 3 * H;
  switch (net.gate) {
    case 0:  // Keras hard sigmoid
      apply(z, gates, KerasHardSigmoid{});
      break;
    case 1:  // torch hard sigmoid
      apply(z, gates, TorchHardSigmoid{});
      break;
    default:  // logistic sigmoid
      apply(z, gates, Sigmoid{});
      break;
  }

  // Cell: c' = f c + i tanh(z_g); h' = o tanh(c'). State components below 1e-30 in magnitude are set to zero, so
  // that a decaying memory never reaches subnormal floats (whose arithmetic costs up to 100x on some CPUs); the
  // effect on the output is below 1e-30.
  const float* __restrict gi = z;
  const float* __restrict gf = z + H;
  const float* __restrict go = z + 2 * H;
  const float* __restrict zg = z + 3 * H;
  for (int k = 0; k < H; ++k) {
    const float cn = flush_tiny(gf[k] * c[k] + gi[k] * tanh_f(zg[k]));
    c_next[k] = cn;
    h_next[k] = flush_tiny(go[k] * tanh_f(cn));
  }

  // y = relu(F h' + b_fc).
  gemv<W>(F, H, net.fc_stride, net.fc_weight, h_next, net.fc_bias, y);
  for (int r = 0; r < F; ++r) bad |= non_finite(y[r]);
  apply(y, F, Relu{});

  // u_j = scale_j tanh(W_out,j . y + b_out,j [+ S_j . x']) + offset_j: one dot product per command (and one more
  // with the skip path).
  for (int j = 0; j < A; ++j) {
    float s = dot_from(net.out_bias[j], net.out_weight + static_cast<std::ptrdiff_t>(j) * F, y, F);
    if (net.skip_weight != nullptr) s = dot_from(s, net.skip_weight + static_cast<std::ptrdiff_t>(j) * I, xh, I);
    bad |= non_finite(s);
    u[j] = net.output_scale[j] * tanh_f(s) + net.output_offset[j];
  }
  return bad == 0;
}

#ifdef AORL_RT_DISPATCH

__attribute__((target("arch=x86-64-v4"))) bool forward_v4(const Network& net, const float* xh, const float* c,
                                                           Scratch scratch, float* c_next, float* h_next,
                                                           float* u) noexcept {
  return forward_impl<16>(net, xh, c, scratch, c_next, h_next, u);
}

__attribute__((target("arch=x86-64-v3"))) bool forward_v3(const Network& net, const float* xh, const float* c,
                                                           Scratch scratch, float* c_next, float* h_next,
                                                           float* u) noexcept {
  return forward_impl<8>(net, xh, c, scratch, c_next, h_next, u);
}

bool forward_base(const Network& net, const float* xh, const float* c, Scratch scratch, float* c_next, float* h_next,
                  float* u) noexcept {
  return forward_impl<4>(net, xh, c, scratch, c_next, h_next, u);
}

#else

constexpr int kNativeLanes =
#if defined(__AVX512F__)
    16;
#elif defined(__AVX__)
    8;
#else
    4;
#endif

#endif

}  // namespace

float tanh_approx(float x) noexcept { return tanh_f(x); }

#ifdef AORL_RT_DISPATCH

using ForwardFn = bool (*)(const Network&, const float*, const float*, Scratch, float*, float*, float*) noexcept;

// The ifunc resolver: runs once, when the program is loaded, before any constructor — and before a sanitizer's
// run-time is set up, so it is built without their checks (an instrumented resolver crashes at load).
extern "C" __attribute__((no_sanitize("address", "undefined"))) ForwardFn aorl_rt_resolve_forward() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("x86-64-v4")) return forward_v4;
  if (__builtin_cpu_supports("x86-64-v3")) return forward_v3;
  return forward_base;
}

bool forward(const Network& net, const float* xh, const float* c, Scratch scratch, float* c_next, float* h_next,
             float* u) noexcept __attribute__((ifunc("aorl_rt_resolve_forward")));

const char* instruction_set() noexcept {
  const ForwardFn f = aorl_rt_resolve_forward();
  if (f == forward_v4) return "x86-64-v4 (AVX-512), chosen at load time";
  if (f == forward_v3) return "x86-64-v3 (AVX2, FMA), chosen at load time";
  return "x86-64 (SSE2), chosen at load time";
}

#else

bool forward(const Network& net, const float* xh, const float* c, Scratch scratch, float* c_next, float* h_next,
             float* u) noexcept {
  return forward_impl<kNativeLanes>(net, xh, c, scratch, c_next, h_next, u);
}

const char* instruction_set() noexcept {
#if defined(__AVX512F__)
  return "AVX-512, fixed at compile time";
#elif defined(__AVX2__)
  return "AVX2, fixed at compile time";
#elif defined(__AVX__)
  return "AVX, fixed at compile time";
#elif defined(__SSE2__)
  return "SSE2, fixed at compile time";
#else
  return "the compiler's default, fixed at compile time";
#endif
}

#endif

}  // namespace aorl::rt::detail
