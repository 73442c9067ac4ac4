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

/// A loop delay that varies from command to command, uniform in [lo, hi] frames. With a mean dwell of M commands
/// (M >= 1), each command keeps the previous command's delay with probability 1 - 1/M and draws a new one otherwise:
/// a pipeline whose speed changes now and then rather than at every frame. M = 1 draws every command, one number of
/// the stream each; M > 1 takes one more number per command, for the keep-or-draw decision. The delay owns the stream
/// it draws from.
class VaryingDelay {
 public:
  VaryingDelay(int lo, int hi, double dwell) : lo_(lo), hi_(hi), dwell_(dwell) {}

  /// The delay of the next command, frames.
  int next();
  /// Starts over (the episode start) on the stream `rng`: the next command draws anew.
  void restart(Rng rng) {
    rng_ = rng;
    current_ = -1;
  }

 private:
  int lo_, hi_;
  double dwell_;
  Rng rng_;
  int current_ = -1;
};

}  // namespace aorl
