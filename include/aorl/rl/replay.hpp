#pragma once
// The replay buffer of RDPG: whole episodes, from which windows of consecutive frames are sampled for truncated
// backpropagation through time.
//
// Indexing (one episode of T transitions; the environment's step(a_t) returns o_{t+1} and r_{t+1}):
//   observations o_0 .. o_T,  actions a_0 .. a_{T-1} (as applied, after clipping),  rewards r_1 .. r_T.
// The network input at frame t is x_t = (o_t, a_{t-1}) with a_{-1} = 0 (the controller's memory is reset at each
// episode start); with a command history of k, x_t = (o_t, a_{t-1}, ..., a_{t-k}), a_{<0} = 0, and with the command
// integral the sum a_0 + ... + a_{t-1} (0 at t = 0) after the commands. A window of length l
// starting at frame s holds the transitions t = s .. s+l-1 and the inputs x_s .. x_{s+l}: the last input is the next
// state h_{t+1} of the last transition.

#include <cstddef>
#include <cstdint>
#include <deque>
#include <vector>

#include <torch/torch.h>

#include "aorl/core/random.hpp"
#include "aorl/rl/networks.hpp"

namespace aorl::rl {

/// One recorded episode, stored as flat float arrays (row-major, one row per frame).
struct Episode {
  std::int64_t length = 0;          ///< T, transitions.
  std::vector<float> observations;  ///< (T + 1) x observation_size: o_0 .. o_T, lambda/D.
  std::vector<float> actions;       ///< T x action_size: a_0 .. a_{T-1} as applied, rad RMS.
  std::vector<float> rewards;       ///< T: r_1 .. r_T (after the learner's reward scale).
  /// The episode ended in a terminal state (runaway): the value after its last transition is not bootstrapped.
  bool terminal = false;
  /// LSTM states recorded while acting, each (T + 1) x lstm_size: row t is the state before input x_t (row 0 is
  /// zero). Filled only when the learner uses stored initial states; empty otherwise.
  std::vector<float> actor_h, actor_c, critic_h, critic_c;
  /// T x action_size: the teacher's command at each frame of the episode, whoever collected it (RdpgConfig::dagger),
  /// rad RMS; empty when not recorded.
  std::vector<float> labels;

  /// Checks the array sizes against T and the given sizes; throws aorl::Error if they disagree.
  void validate(std::int64_t observation_size, std::int64_t action_size, std::int64_t lstm_size) const;
};

/// The episode with each transition credited the reward `frames` frames later: transition t of the result carries
/// r_{t+1+frames}, and the last `frames` transitions (whose later reward was not observed) are dropped, with their
/// observations, actions, labels and stored states; a terminal episode stays terminal, its last transition carrying the
/// terminal reward. Of length 0 if the episode is not longer than `frames`. RdpgConfig::reward_shift.
Episode shift_rewards(const Episode& episode, std::int64_t frames);

/// N windows of l frames, time-major. All tensors are float32 on the requested device.
struct SequenceBatch {
  torch::Tensor inputs;       ///< [l + 1, N, obs + k act]: x_t = (o_t, a_{t-1}, .., a_{t-k}) for t = s .. s+l.
  torch::Tensor actions;      ///< [l, N, act]: a_t for t = s .. s+l-1, rad RMS.
  torch::Tensor labels;       ///< [l, N, act]: the teacher's command at t (Episode::labels), a_t where not recorded.
  torch::Tensor rewards;      ///< [l, N, 1]: r_{t+1}.
  torch::Tensor terminal;     ///< [l, N, 1]: 1 where the transition ended the episode in a terminal state.
  torch::Tensor mask;         ///< [l, N, 1]: 1 for transitions inside the episode, 0 for right padding.
  torch::Tensor burn_in;      ///< [b, N, obs + k act]: x_{s-b} .. x_{s-1}, left-padded with zeros before frame 0.
  torch::Tensor burn_in_keep; ///< [b, N, 1]: 0 on the left padding (the LSTM state stays zero there), else 1.
  LstmState actor_state;      ///< Stored actor state before x_s ([N, lstm]); undefined unless states are stored.
  LstmState critic_state;     ///< Stored critic state before x_s; undefined unless states are stored.
  std::vector<std::size_t> episode;  ///< Buffer index of each window's episode (at sampling time).
  std::vector<std::int64_t> start;   ///< Each window's first frame s.
};

/// Which window to take: episode `episode` (buffer index), frames from `start`.
struct WindowRef {
  std::size_t episode = 0;
  std::int64_t start = 0;
};

/// A first-in first-out buffer of whole episodes.
class ReplayBuffer {
 public:
  /// `capacity` in episodes; the oldest episode is dropped when a new one exceeds it. Batches hold the inputs of the
  /// networks of `network` (NetworkConfig::input_size() per frame: its command history, integral and input memory,
  /// built from the episode start as an acting controller builds them); the episodes do not depend on them.
  ReplayBuffer(const NetworkConfig& network, std::size_t capacity);
  /// For networks of these sizes, `command_history` commands per input and, with `command_integral`, their sum.
  ReplayBuffer(std::int64_t observation_size, std::int64_t action_size, std::size_t capacity,
               std::int64_t command_history = 1, bool command_integral = false);

  /// Adds an episode (validated against the buffer's sizes); episodes of length 0 are ignored.
  void add(Episode episode);

  std::size_t size() const { return episodes_.size(); }
  std::size_t capacity() const { return capacity_; }
  std::int64_t transitions() const;
  const Episode& episode(std::size_t i) const { return episodes_.at(i); }
  bool has_stored_states() const;

  /// Number of window starts for length l: for each episode max(1, T - l + 1) (a shorter episode gives one window,
  /// padded on the right and masked).
  std::int64_t valid_starts(std::int64_t length) const;

  /// Samples `batch_size` windows of `length` frames uniformly over all valid starts of all episodes (with
  /// replacement), drawing only from `rng`, with `burn_in` frames before each window.
  SequenceBatch sample(std::int64_t batch_size, std::int64_t length, std::int64_t burn_in, Rng& rng,
                       const torch::Device& device = torch::kCPU) const;

  /// The batch of the given windows (what sample() builds after drawing them).
  SequenceBatch make_batch(const std::vector<WindowRef>& windows, std::int64_t length, std::int64_t burn_in,
                           const torch::Device& device = torch::kCPU) const;

  /// Writes every episode into `archive` under `prefix` (tensors), and reads it back; load replaces the contents and
  /// throws aorl::Error if the stored sizes disagree with this buffer's.
  void save(torch::serialize::OutputArchive& archive, const std::string& prefix) const;
  void load(torch::serialize::InputArchive& archive, const std::string& prefix);

 private:
  // Whether a row x_t depends on every earlier frame of its episode (command integral, input memory).
  bool rows_span_the_episode() const;
  // The rows x_0 .. x_T of `e` (T + 1 rows of NetworkConfig::input_size() floats), built frame by frame from the
  // episode start as an acting controller builds them (so in the same float order), or only the frames
  // first - command_history .. last when a row depends on the last command_history commands alone; `rows` then holds
  // the rows first .. last.
  void build_rows(const Episode& e, std::int64_t first, std::int64_t last, std::vector<float>& rows) const;
  // Appends the rows of `e` to rows_ when rows_span_the_episode() (add and load, so that rows_ follows episodes_).
  void cache_rows(const Episode& e);

  NetworkConfig network_;  // the sizes and the layout of the inputs
  std::size_t capacity_;
  std::deque<Episode> episodes_;
  // With rows_span_the_episode(), each episode's rows x_0 .. x_T, built once as it enters the buffer (else a window
  // late in a 5000-frame episode rebuilt 5000 rows: 3.7 ms a batch, rl_step_bench); empty otherwise.
  std::deque<std::vector<float>> rows_;
};

}  // namespace aorl::rl
