#pragma once
// Does the critic point the actor the right way? The actor learns only through the critic's action gradient
// dQ(h_t, a)/da at a = pi(h_t) (section 2 of the paper), so that gradient is what a plateau can come from. This check
// measures it against the closed loop itself:
//
//   critic:   dQ/da_i at (h_t, a_t), h_t the critic's LSTM run over the noise-free episode from its start;
//   measured: (G_t(a_t + delta e_i) - G_t(a_t - delta e_i)) / (2 delta), with the discounted return
//             G_t = sum_{k < horizon} gamma^k r_{t+1+k} (the learner's reward scale and shift) from frame t of the
//             same episode (same seed: same disturbance, noise and delays) with the command of frame t offset and the
//             policy acting after it: a central difference of Q^pi(h_t, .), which the critic is trained to be.
//
// Over sampled frames and both axes, `cosine` (1 = the same direction, 0 = unrelated) and `sign_agreement` (the share
// of components whose sign agrees) say whether the actor's updates go where the return improves; `slope` (least
// squares of the critic's on the measured gradient) says whether their size is right. On the unperturbed frames the
// critic's Q is compared with the measured return (bias and correlation). The measured return is truncated at
// `horizon` frames and at the episode's end (a frame is sampled only if `horizon` frames follow it), so for gamma near
// 1 and short episodes it is an approximation of what Q estimates (truncation weight gamma^horizon, reported).

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "aorl/rl/rdpg.hpp"

namespace aorl::rl {

/// What to sample.
struct CriticCheckOptions {
  std::vector<std::uint64_t> seeds;     ///< Episodes (environment seeds); empty = the learner's evaluation seeds.
  std::int64_t frames_per_episode = 8;  ///< Frames sampled per episode, evenly spaced over those with a full horizon.
  std::int64_t first_frame = 50;        ///< Earliest sampled frame (past the start-up of the episode).
  double delta_rad = 0.0;               ///< Offset of the command, rad; 0 = 1 % of the actor's action limit.
  /// Frames of return after the offset command; 0 = the frames until gamma^k < 1e-3, at most half the episode.
  std::int64_t horizon = 0;
};

/// One sampled frame and axis.
struct CriticCheckSample {
  std::uint64_t seed = 0;
  std::int64_t frame = 0;
  std::int64_t axis = 0;
  double critic_gradient = 0.0;    ///< dQ/da_axis at (h_t, a_t), reward units per rad.
  double measured_gradient = 0.0;  ///< The central difference of the measured return, reward units per rad.
};

/// The result.
struct CriticCheck {
  std::vector<CriticCheckSample> samples;
  std::int64_t horizon = 0;        ///< Frames of return used.
  double truncation_weight = 0.0;  ///< gamma^horizon: the weight of what the truncated return leaves out.
  double delta_rad = 0.0;          ///< The command offset used, rad.
  double cosine = 0.0;             ///< Of the critic's and the measured gradients over all samples.
  double sign_agreement = 0.0;     ///< Share of samples whose two gradients have the same sign.
  double slope = 0.0;              ///< Least squares critic = slope * measured (1 = the right size).
  double q_mean = 0.0;             ///< Mean Q(h_t, a_t) over the unperturbed frames with a full horizon.
  double return_mean = 0.0;        ///< Mean measured return G_t over the same frames.
  double q_return_correlation = 0.0;  ///< Correlation of Q and G over those frames.
};

/// Runs the check with the learner's current actor and critic (e.g. after load_checkpoint) on its environment. Throws
/// aorl::Error if the episodes are too short for one frame with the horizon.
CriticCheck check_critic(Rdpg& learner, const CriticCheckOptions& options = {});

/// The scalars and the samples as JSON (units in the keys' documentation above).
nlohmann::json to_json(const CriticCheck& check);

}  // namespace aorl::rl
