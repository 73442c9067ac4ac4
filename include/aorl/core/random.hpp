#pragma once
// Named random streams derived from one seed. Each purpose (a disturbance source, sensor noise, exploration, replay
// sampling) draws from its own stream, so adding or removing one source never changes the numbers of the others.

#include <cstdint>
#include <random>
#include <string_view>

namespace aorl {

/// The random engine used everywhere in aorl (64-bit Mersenne twister; its sequence is fixed by the C++ standard).
using Rng = std::mt19937_64;

/// Mixes a 64-bit value (SplitMix64 finaliser); used to derive independent seeds.
std::uint64_t mix_seed(std::uint64_t value);

/// Derives independent random streams from one seed by name and index.
class RandomStreams {
 public:
  explicit RandomStreams(std::uint64_t seed) : seed_(seed) {}

  /// The seed these streams derive from.
  std::uint64_t seed() const { return seed_; }

  /// A seed for the stream `name` (e.g. "disturbance", "sensor_noise") with sub-index `index`.
  std::uint64_t derive(std::string_view name, std::uint64_t index = 0) const;

  /// A fresh engine for the stream `name` / `index`; the same arguments always give the same sequence.
  Rng stream(std::string_view name, std::uint64_t index = 0) const { return Rng(derive(name, index)); }

 private:
  std::uint64_t seed_;
};

/// A standard normal deviate from `rng` by the Box-Muller method, identical on every standard library (std::normal_
/// distribution is implementation-defined).
double standard_normal(Rng& rng);

/// A uniform deviate in [lo, hi) from `rng`, identical on every standard library.
double uniform(Rng& rng, double lo, double hi);

/// A uniform integer in [lo, hi] (both included) from `rng`, identical on every standard library.
int uniform_int(Rng& rng, int lo, int hi);

}  // namespace aorl
