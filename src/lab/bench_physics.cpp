#include "aorl/lab/bench_physics.hpp"

#include <algorithm>
#include <cmath>

#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::lab {

// ---------------------------------------------------------------------------------------------------------------
// SLM.

SlmModel::SlmModel(const SlmParams& params) : params_(params) {
  mid_ = 0.5 * (params.window_min + params.window_max);
  half_ = 0.5 * (params.window_max - params.window_min);

  // Pixel centres across the pupil, x and y in [-1, 1]; each row's right-most pixel inside the unit circle.
  const int n = params.pupil_pixels;
  row_y_.resize(n);
  row_edge_.resize(n);
  edge_sum_ = 0.0;
  for (int j = 0; j < n; ++j) {
    const double y = (j + 0.5) / n * 2.0 - 1.0;
    double edge = -1.0;
    for (int i = n - 1; i >= 0; --i) {
      const double x = (i + 0.5) / n * 2.0 - 1.0;
      if (x * x + y * y <= 1.0) {
        edge = x;
        break;
      }
    }
    row_y_[j] = y;
    row_edge_[j] = std::max(edge, 0.0);  // a row without pupil pixels contributes nothing
    edge_sum_ += 2.0 * row_edge_[j];
  }
}

double SlmModel::phase(double level) const {
  const double e = params_.nonlinearity;
  const double u = (level - mid_) / half_;
  const double a = std::abs(u);
  if (a <= 1.0) return (u + e * u * u * u) / (1.0 + e);
  // Beyond the window: continue with the slope at its edge, flattening over saturation_levels.
  const double slope = (1.0 + 3.0 * e) / (1.0 + e);
  const double s = params_.saturation_levels / half_;
  return std::copysign(1.0 + slope * s * (1.0 - std::exp(-(a - 1.0) / s)), u);
}

int SlmModel::level(double w) const {
  const double v = std::nearbyint(mid_ + half_ * w);
  const double lo = params_.window_min;
  const double hi = params_.window_max;
  return static_cast<int>(std::clamp(std::isfinite(v) ? v : mid_, lo, hi));
}

Eigen::Vector2d SlmModel::shift_lambda_d(double w_x, double w_y, bool& clipped) const {
  clipped = false;
  auto shown = [&](double w) {
    const double v = mid_ + half_ * w;
    if (v < params_.window_min - 0.5 || v > params_.window_max + 0.5) clipped = true;
    return phase(level(w));
  };
  // G-tilt: the mean phase gradient, sum over rows (columns) of the edge-to-edge phase difference over the chord.
  double gx = 0.0, gy = 0.0;
  const auto n = row_y_.size();
  for (Eigen::Index j = 0; j < n; ++j) {
    const double c = row_y_[j];
    const double e = row_edge_[j];
    if (e <= 0.0) continue;
    gx += shown(w_x * e + w_y * c) - shown(-w_x * e + w_y * c);
    gy += shown(w_x * c + w_y * e) - shown(w_x * c - w_y * e);
  }
  return Eigen::Vector2d(gx / edge_sum_, gy / edge_sum_) * params_.range_lambda_d;
}

// ---------------------------------------------------------------------------------------------------------------
// Bench.

BenchPhysics::BenchPhysics(const config::Scenario& scenario, const BenchParams& params)
    : scenario_(scenario),
      params_(params),
      slm_(params.slm),
      disturbance_(loop::make_disturbance(scenario.disturbance)),
      delay_(params.delay.min_frames, params.delay.max_frames, params.delay.dwell_frames),
      scratch_(Eigen::VectorXd::Zero(2)) {
  reset(1);
}

void BenchPhysics::reset(std::uint64_t seed) {
  const RandomStreams streams(seed);
  disturbance_.reset(streams, static_cast<std::size_t>(scenario_.loop.episode_length), scenario_.loop.rate_hz);
  noise_rng_ = streams.stream("sensor_noise");
  delay_.restart(streams.stream("bench_delay"));
  frame_ = BenchFrame{};
  frame_.frame = static_cast<std::uint64_t>(-1);  // advance() makes frame 0 next
}

const BenchFrame& BenchPhysics::advance(const Eigen::Vector2d& command_lambda_d, bool fresh) {
  const std::uint64_t now = absolute_frame_++;
  ++frame_.frame;

  // 1. Queue a new command: computed from the previous frame, it is displayed from now - 1 + d on.
  frame_.delay_frames = 0;
  if (fresh) {
    const int d = delay_.next();
    frame_.delay_frames = d;
    const std::uint64_t due = now + static_cast<std::uint64_t>(d) - 1;
    // A free slot (the queue holds at most max_frames + 1 live entries).
    Pending* slot = &pending_[0];
    for (Pending& p : pending_) {
      if (!p.used) {
        slot = &p;
        break;
      }
    }
    *slot = Pending{due, ++issued_, command_lambda_d, true};
  }

  // 2. The newest command whose time has come goes on display; older ones due now are dropped.
  for (Pending& p : pending_) {
    if (!p.used || p.due > now) continue;
    if (p.issued > shown_issue_) {
      shown_issue_ = p.issued;
      shown_ = p.value;
    }
    p.used = false;
  }
  frame_.correction = shown_;

  // 3-4. The SLM shows disturbance minus correction as a ramp; the liquid crystal follows it; the PSF shifts.
  disturbance_.value(static_cast<std::size_t>(frame_.frame), scratch_);
  frame_.disturbance = scratch_.head<2>();
  const double range = params_.slm.range_lambda_d;
  const Eigen::Vector2d target = (frame_.disturbance - frame_.correction) / range;
  lc_state_ += params_.slm.response * (target - lc_state_);
  frame_.shift = slm_.shift_lambda_d(lc_state_[0], lc_state_[1], frame_.clipped);

  // 5. The camera's centre of gravity.
  frame_.observation = frame_.shift;
  if (const double sigma = scenario_.sensor.noise_rms; sigma > 0.0) {
    for (int i = 0; i < 2; ++i) frame_.observation[i] += sigma * standard_normal(noise_rng_);
  }
  return frame_;
}

}  // namespace aorl::lab
