#pragma once
// Tip/tilt disturbance sources. A source produces, frame by frame, a disturbance in lambda/D for each axis; sources
// are composed by summing them. Each source draws its randomness from its own stream, handed to it at reset.

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "aorl/core/random.hpp"

namespace aorl::disturbance {

/// One disturbance source. reset() may allocate; value() must not.
class Source {
 public:
  virtual ~Source() = default;

  /// Starts a new episode of `n_frames` frames at `rate_hz`, drawing any randomness (random phases, a new power-law
  /// realization, ...) from `rng`.
  virtual void reset(Rng& rng, std::size_t n_frames, double rate_hz) = 0;

  /// Adds this source's disturbance at frame `k` (0-based within the episode) to `out` (one entry per axis, lambda/D).
  /// Frames beyond n_frames are allowed and must stay defined (sources wrap or continue).
  virtual void add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) = 0;

  /// A short human-readable description, e.g. "vibration x 13 Hz 0.5 lambda/D".
  virtual std::string describe() const = 0;
};

/// The sum of several sources, each with its own random stream "disturbance"/index derived from the episode seed.
class Sum {
 public:
  explicit Sum(std::size_t n_axes) : n_axes_(n_axes) {}

  void add(std::unique_ptr<Source> source) { sources_.push_back(std::move(source)); }

  std::size_t size() const { return sources_.size(); }
  std::size_t n_axes() const { return n_axes_; }
  const Source& source(std::size_t i) const { return *sources_[i]; }

  /// Resets every source with its own stream derived from `streams`.
  void reset(const RandomStreams& streams, std::size_t n_frames, double rate_hz);

  /// Writes the summed disturbance at frame k into out (lambda/D); does not allocate.
  void value(std::size_t k, Eigen::Ref<Eigen::VectorXd> out);

 private:
  std::size_t n_axes_;
  std::vector<std::unique_ptr<Source>> sources_;
};

}  // namespace aorl::disturbance
