#pragma once
// The loop's delay: what a frame shows when every command draws its own delay.

#include <vector>

namespace aorl::loop {

/// The probabilities q_i that a frame shows the position commanded lag_min + i frames before it (i = 0 .. jitter),
/// when every command draws its own delay uniformly in [lag_min, lag_min + jitter] frames, independently of the others,
/// and the corrector shows the newest position that has arrived (loop::TipTiltEnvironment with loop.lag_jitter_frames,
/// the bench emulator): q_i = P(d > lag_min) ... P(d > lag_min + i - 1) P(d <= lag_min + i). They sum to 1; jitter 0
/// gives {1}. For a delay of 2 or 3 frames, {1/2, 1/2}.
std::vector<double> shown_lag_probabilities(int lag_min_frames, int jitter_frames);

}  // namespace aorl::loop
