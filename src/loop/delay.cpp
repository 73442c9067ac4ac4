#include "aorl/loop/delay.hpp"

#include "aorl/core/error.hpp"

namespace aorl::loop {

std::vector<double> shown_lag_probabilities(int lag_min_frames, int jitter_frames) {
  if (lag_min_frames < 0 || jitter_frames < 0) {
    fail("shown_lag_probabilities: lag {} and jitter {} frames must not be negative", lag_min_frames, jitter_frames);
  }
  // A frame shows lag lag_min + i when the i newer commands are all still in flight and this one has arrived.
  const double values = jitter_frames + 1.0;
  std::vector<double> q;
  double in_flight = 1.0;
  for (int i = 0; i <= jitter_frames; ++i) {
    q.push_back(in_flight * (i + 1.0) / values);  // P(d <= lag_min + i)
    in_flight *= (jitter_frames - i) / values;    // P(d > lag_min + i)
  }
  return q;
}

}  // namespace aorl::loop
