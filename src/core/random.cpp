#include "aorl/core/random.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace aorl {

std::uint64_t mix_seed(std::uint64_t value) {
  value += 0x9e3779b97f4a7c15ULL;
  value = (value ^ (value >> 30)) * 0xbf58476d1ce4e5b9ULL;
  value = (value ^ (value >> 27)) * 0x94d049bb133111ebULL;
  return value ^ (value >> 31);
}

std::uint64_t RandomStreams::derive(std::string_view name, std::uint64_t index) const {
  // FNV-1a of the name, then mixed with the seed and the index.
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  for (unsigned char c : name) {
    hash ^= c;
    hash *= 0x100000001b3ULL;
  }
  return mix_seed(mix_seed(seed_ ^ hash) + index);
}

double uniform(Rng& rng, double lo, double hi) {
  // 53 random bits -> [0, 1).
  const double u = static_cast<double>(rng() >> 11) * 0x1.0p-53;
  return lo + (hi - lo) * u;
}

int uniform_int(Rng& rng, int lo, int hi) {
  const double span = hi - lo;
  return lo + static_cast<int>(std::min(span, std::floor(uniform(rng, 0.0, span + 1.0))));
}

int VaryingDelay::next() {
  const bool keep = current_ >= 0 && dwell_ > 1.0 && uniform(rng_, 0.0, 1.0) >= 1.0 / dwell_;
  if (!keep) current_ = uniform_int(rng_, lo_, hi_);
  return current_;
}

double standard_normal(Rng& rng) {
  // Box-Muller; one of the pair is used so that the stream position depends only on the number of draws.
  double u1 = uniform(rng, 0.0, 1.0);
  while (u1 <= 0.0) u1 = uniform(rng, 0.0, 1.0);
  const double u2 = uniform(rng, 0.0, 1.0);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace aorl
