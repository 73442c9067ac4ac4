#include "aorl/rl/replay.hpp"

#include <algorithm>
#include <cstring>

#include "aorl/core/error.hpp"

namespace aorl::rl {

void Episode::validate(std::int64_t observation_size, std::int64_t action_size, std::int64_t lstm_size) const {
  const auto T = static_cast<std::size_t>(length);
  if (length < 0) fail("replay episode has negative length {}", length);
  if (observations.size() != (T + 1) * static_cast<std::size_t>(observation_size) ||
      actions.size() != T * static_cast<std::size_t>(action_size) || rewards.size() != T) {
    fail("replay episode of length {} has {} observation, {} action and {} reward values (expected {}, {}, {})",
         length, observations.size(), actions.size(), rewards.size(), (T + 1) * observation_size, T * action_size,
         T);
  }
  if (!labels.empty() && labels.size() != T * static_cast<std::size_t>(action_size)) {
    fail("replay episode of length {} has {} label values (expected {})", length, labels.size(), T * action_size);
  }
  if (!actor_h.empty()) {
    const auto n = (T + 1) * static_cast<std::size_t>(lstm_size);
    if (lstm_size <= 0 || actor_h.size() != n || actor_c.size() != n || critic_h.size() != n ||
        critic_c.size() != n) {
      fail("replay episode of length {} has stored LSTM states of the wrong size", length);
    }
  }
}

Episode shift_rewards(const Episode& episode, std::int64_t frames) {
  if (frames < 0) fail("shift_rewards: the shift must be >= 0 frames, got {}", frames);
  const std::int64_t T = episode.length;
  const std::int64_t kept = std::max<std::int64_t>(0, T - frames);
  // Rows per frame of each array, from its size (T + 1 rows for frame arrays, T for actions).
  auto first_rows = [](const std::vector<float>& v, std::int64_t rows_in, std::int64_t rows_out) {
    if (v.empty() || rows_in == 0) return std::vector<float>{};
    const auto width = static_cast<std::ptrdiff_t>(v.size() / static_cast<std::size_t>(rows_in));
    return std::vector<float>(v.begin(), v.begin() + width * rows_out);
  };
  Episode out;
  out.length = kept;
  out.terminal = episode.terminal && kept > 0;
  out.observations = first_rows(episode.observations, T + 1, kept + 1);
  out.actions = first_rows(episode.actions, T, kept);
  out.labels = first_rows(episode.labels, T, kept);
  out.rewards.assign(episode.rewards.begin() + (T - kept), episode.rewards.end());
  out.actor_h = first_rows(episode.actor_h, T + 1, kept + 1);
  out.actor_c = first_rows(episode.actor_c, T + 1, kept + 1);
  out.critic_h = first_rows(episode.critic_h, T + 1, kept + 1);
  out.critic_c = first_rows(episode.critic_c, T + 1, kept + 1);
  return out;
}

ReplayBuffer::ReplayBuffer(const NetworkConfig& network, std::size_t capacity)
    : network_(network), capacity_(capacity) {
  if (network.observation_size < 1 || network.action_size < 1 || network.command_history < 1) {
    fail("replay buffer sizes must be positive");
  }
  if (capacity < 1) fail("replay buffer capacity must be at least 1 episode");
  static_cast<void>(InputMemory(network));  // throws on an invalid input memory
}

namespace {

NetworkConfig input_layout(std::int64_t observation_size, std::int64_t action_size, std::int64_t command_history,
                           bool command_integral) {
  NetworkConfig n;
  n.observation_size = observation_size;
  n.action_size = action_size;
  n.command_history = command_history;
  n.command_integral = command_integral;
  return n;
}

}  // namespace

ReplayBuffer::ReplayBuffer(std::int64_t observation_size, std::int64_t action_size, std::size_t capacity,
                           std::int64_t command_history, bool command_integral)
    : ReplayBuffer(input_layout(observation_size, action_size, command_history, command_integral), capacity) {}

namespace {

std::int64_t stored_lstm_size(const Episode& e) {
  return e.actor_h.empty() ? 0 : static_cast<std::int64_t>(e.actor_h.size()) / (e.length + 1);
}

}  // namespace

void ReplayBuffer::add(Episode episode) {
  if (episode.length == 0) return;
  const auto lstm = stored_lstm_size(episode);
  episode.validate(network_.observation_size, network_.action_size, lstm);
  if (!episodes_.empty() && stored_lstm_size(episodes_.front()) != lstm) {
    fail("replay episodes must all have stored LSTM states of the same size, or none");
  }
  cache_rows(episode);
  episodes_.push_back(std::move(episode));
  while (episodes_.size() > capacity_) {
    episodes_.pop_front();
    if (!rows_.empty()) rows_.pop_front();
  }
}

void ReplayBuffer::cache_rows(const Episode& e) {
  if (!rows_span_the_episode()) return;
  std::vector<float> rows;
  build_rows(e, 0, e.length, rows);
  rows_.push_back(std::move(rows));
}

bool ReplayBuffer::rows_span_the_episode() const {
  return network_.command_integral || !network_.input_memory.empty();
}

void ReplayBuffer::build_rows(const Episode& e, std::int64_t first, std::int64_t last,
                              std::vector<float>& rows) const {
  const auto O = network_.observation_size;
  const auto A = network_.action_size;
  const auto F = network_.input_size();
  rows.assign(static_cast<std::size_t>((last - first + 1) * F), 0.0F);
  InputRows row(network_);
  std::vector<float> x(static_cast<std::size_t>(F));
  const auto from = rows_span_the_episode()
                        ? 0
                        : std::max<std::int64_t>(0, first - std::max(network_.command_history,
                                                                     network_.observation_history));
  for (auto t = from; t <= last; ++t) {
    row.write(e.observations.data() + t * O, x.data());
    if (t >= first) std::copy(x.begin(), x.end(), rows.begin() + (t - first) * F);
    if (t < e.length) row.push(e.actions.data() + t * A);
  }
}

std::int64_t ReplayBuffer::transitions() const {
  std::int64_t n = 0;
  for (const auto& e : episodes_) n += e.length;
  return n;
}

bool ReplayBuffer::has_stored_states() const { return !episodes_.empty() && !episodes_.front().actor_h.empty(); }

std::int64_t ReplayBuffer::valid_starts(std::int64_t length) const {
  std::int64_t n = 0;
  for (const auto& e : episodes_) n += std::max<std::int64_t>(1, e.length - length + 1);
  return n;
}

SequenceBatch ReplayBuffer::sample(std::int64_t batch_size, std::int64_t length, std::int64_t burn_in, Rng& rng,
                                   const torch::Device& device) const {
  if (episodes_.empty()) fail("cannot sample from an empty replay buffer");
  // Cumulative window counts, then one uniform draw per window over all of them.
  std::vector<std::int64_t> cumulative(episodes_.size());
  std::int64_t total = 0;
  for (std::size_t i = 0; i < episodes_.size(); ++i) {
    total += std::max<std::int64_t>(1, episodes_[i].length - length + 1);
    cumulative[i] = total;
  }
  std::vector<WindowRef> windows(static_cast<std::size_t>(batch_size));
  for (auto& w : windows) {
    auto k = static_cast<std::int64_t>(uniform(rng, 0.0, 1.0) * static_cast<double>(total));
    k = std::min(k, total - 1);
    const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), k);
    w.episode = static_cast<std::size_t>(it - cumulative.begin());
    w.start = k - (w.episode == 0 ? 0 : cumulative[w.episode - 1]);
  }
  return make_batch(windows, length, burn_in, device);
}

SequenceBatch ReplayBuffer::make_batch(const std::vector<WindowRef>& windows, std::int64_t length,
                                       std::int64_t burn_in, const torch::Device& device) const {
  const auto N = static_cast<std::int64_t>(windows.size());
  const auto A = network_.action_size;
  const auto F = network_.input_size();
  const bool stored = has_stored_states();
  const auto H = stored ? stored_lstm_size(episodes_.front()) : 0;

  auto zeros = [](std::initializer_list<std::int64_t> shape) { return torch::zeros(shape, torch::kFloat32); };
  SequenceBatch b;
  b.inputs = zeros({length + 1, N, F});
  b.actions = zeros({length, N, A});
  b.labels = zeros({length, N, A});
  b.rewards = zeros({length, N, 1});
  b.terminal = zeros({length, N, 1});
  b.mask = zeros({length, N, 1});
  b.burn_in = zeros({burn_in, N, F});
  b.burn_in_keep = zeros({burn_in, N, 1});
  LstmState actor, critic;
  if (stored) {
    actor = {zeros({N, H}), zeros({N, H})};
    critic = {zeros({N, H}), zeros({N, H})};
  }
  float* inputs = b.inputs.data_ptr<float>();
  float* actions = b.actions.data_ptr<float>();
  float* labels = b.labels.data_ptr<float>();
  float* rewards = b.rewards.data_ptr<float>();
  float* terminal = b.terminal.data_ptr<float>();
  float* mask = b.mask.data_ptr<float>();
  float* burn = b.burn_in.data_ptr<float>();
  float* keep = b.burn_in_keep.data_ptr<float>();

  std::vector<float> window_rows;
  for (std::int64_t n = 0; n < N; ++n) {
    const auto& w = windows[static_cast<std::size_t>(n)];
    if (w.episode >= episodes_.size()) fail("window episode {} out of range ({})", w.episode, episodes_.size());
    const Episode& e = episodes_[w.episode];
    const auto T = e.length;
    const auto s = w.start;
    if (s < 0 || s >= T) fail("window start {} out of range for an episode of {} transitions", s, T);

    // The rows x_t = (o_t, a_{t-1}, ..., a_{t-k}[, u_{t-1}][, the averages]) of the frames the window and its burn-in
    // read, first <= t <= last: the episode's cached rows, or built here from k frames before `first`.
    const bool cached = !rows_.empty();
    const auto first = cached ? 0 : std::max<std::int64_t>(0, s - burn_in);
    const auto last = std::min(T, s + length);
    if (!cached) build_rows(e, first, last, window_rows);
    const std::vector<float>& rows = cached ? rows_[w.episode] : window_rows;
    // Row x_t into `dst` ([F] floats), first <= t <= last.
    auto put_input = [&](std::int64_t t, float* dst) {
      std::copy_n(rows.begin() + (t - first) * F, F, dst);
    };
    for (std::int64_t k = 0; k <= length; ++k) {
      const auto t = s + k;
      if (t <= T) put_input(t, inputs + (k * N + n) * F);
      if (k < length && t < T) {
        std::memcpy(actions + (k * N + n) * A, e.actions.data() + t * A, sizeof(float) * static_cast<std::size_t>(A));
        const auto& label = e.labels.empty() ? e.actions : e.labels;
        std::memcpy(labels + (k * N + n) * A, label.data() + t * A, sizeof(float) * static_cast<std::size_t>(A));
        rewards[k * N + n] = e.rewards[static_cast<std::size_t>(t)];
        mask[k * N + n] = 1.0F;
        terminal[k * N + n] = (e.terminal && t == T - 1) ? 1.0F : 0.0F;
      }
    }
    for (std::int64_t k = 0; k < burn_in; ++k) {
      const auto t = s - burn_in + k;
      if (t < 0) continue;
      put_input(t, burn + (k * N + n) * F);
      keep[k * N + n] = 1.0F;
    }
    if (stored) {
      auto copy_state = [&](const std::vector<float>& src, torch::Tensor& dst) {
        std::memcpy(dst.data_ptr<float>() + n * H, src.data() + s * H, sizeof(float) * static_cast<std::size_t>(H));
      };
      copy_state(e.actor_h, actor.h);
      copy_state(e.actor_c, actor.c);
      copy_state(e.critic_h, critic.h);
      copy_state(e.critic_c, critic.c);
    }
    b.episode.push_back(w.episode);
    b.start.push_back(s);
  }

  if (device != torch::Device(torch::kCPU)) {
    for (auto* t : {&b.inputs, &b.actions, &b.labels, &b.rewards, &b.terminal, &b.mask, &b.burn_in,
                    &b.burn_in_keep}) {
      *t = t->to(device);
    }
    if (stored) {
      actor = {actor.h.to(device), actor.c.to(device)};
      critic = {critic.h.to(device), critic.c.to(device)};
    }
  }
  b.actor_state = actor;
  b.critic_state = critic;
  return b;
}

// ---------------------------------------------------------------------------------------------------------------
// Serialization: every episode concatenated into a few tensors.

namespace {

torch::Tensor to_tensor(const std::vector<float>& v) {
  return torch::from_blob(const_cast<float*>(v.data()), {static_cast<std::int64_t>(v.size())}, torch::kFloat32)
      .clone();
}

}  // namespace

void ReplayBuffer::save(torch::serialize::OutputArchive& archive, const std::string& prefix) const {
  const auto E = static_cast<std::int64_t>(episodes_.size());
  auto lengths = torch::zeros({E}, torch::kInt64);
  auto terminal = torch::zeros({E}, torch::kInt64);
  auto labelled = torch::zeros({E}, torch::kInt64);
  std::vector<float> obs, act, rew, ah, ac, ch, cc, lab;
  for (std::int64_t i = 0; i < E; ++i) {
    const auto& e = episodes_[static_cast<std::size_t>(i)];
    lengths[i] = e.length;
    terminal[i] = e.terminal ? 1 : 0;
    labelled[i] = e.labels.empty() ? 0 : 1;
    lab.insert(lab.end(), e.labels.begin(), e.labels.end());
    obs.insert(obs.end(), e.observations.begin(), e.observations.end());
    act.insert(act.end(), e.actions.begin(), e.actions.end());
    rew.insert(rew.end(), e.rewards.begin(), e.rewards.end());
    ah.insert(ah.end(), e.actor_h.begin(), e.actor_h.end());
    ac.insert(ac.end(), e.actor_c.begin(), e.actor_c.end());
    ch.insert(ch.end(), e.critic_h.begin(), e.critic_h.end());
    cc.insert(cc.end(), e.critic_c.begin(), e.critic_c.end());
  }
  const auto lstm = episodes_.empty() ? 0 : stored_lstm_size(episodes_.front());
  archive.write(prefix + "sizes", torch::tensor({network_.observation_size, network_.action_size, lstm,
                                                 static_cast<std::int64_t>(capacity_)}, torch::kInt64));
  archive.write(prefix + "lengths", lengths);
  archive.write(prefix + "terminal", terminal);
  archive.write(prefix + "observations", to_tensor(obs));
  archive.write(prefix + "actions", to_tensor(act));
  archive.write(prefix + "rewards", to_tensor(rew));
  archive.write(prefix + "actor_h", to_tensor(ah));
  archive.write(prefix + "actor_c", to_tensor(ac));
  archive.write(prefix + "critic_h", to_tensor(ch));
  archive.write(prefix + "critic_c", to_tensor(cc));
  archive.write(prefix + "labelled", labelled);
  archive.write(prefix + "labels", to_tensor(lab));
}

void ReplayBuffer::load(torch::serialize::InputArchive& archive, const std::string& prefix) {
  const auto O = network_.observation_size;
  const auto A = network_.action_size;
  torch::Tensor sizes, lengths, terminal, obs, act, rew, ah, ac, ch, cc;
  archive.read(prefix + "sizes", sizes);
  archive.read(prefix + "lengths", lengths);
  archive.read(prefix + "terminal", terminal);
  archive.read(prefix + "observations", obs);
  archive.read(prefix + "actions", act);
  archive.read(prefix + "rewards", rew);
  archive.read(prefix + "actor_h", ah);
  archive.read(prefix + "actor_c", ac);
  archive.read(prefix + "critic_h", ch);
  archive.read(prefix + "critic_c", cc);
  // Labels (RdpgConfig::dagger): absent from buffers saved before they existed, which then have none.
  torch::Tensor labelled, lab;
  if (!archive.try_read(prefix + "labelled", labelled) || !archive.try_read(prefix + "labels", lab)) {
    labelled = torch::zeros({lengths.numel()}, torch::kInt64);
    lab = torch::zeros({0}, torch::kFloat32);
  }
  if (sizes.numel() != 4 || sizes[0].item<std::int64_t>() != O || sizes[1].item<std::int64_t>() != A) {
    fail("stored replay buffer has other observation/action sizes than this learner ({}, {})", O, A);
  }
  const auto lstm = sizes[2].item<std::int64_t>();
  const auto E = lengths.numel();
  auto f = [](const torch::Tensor& t) { return t.contiguous().to(torch::kFloat32); };
  obs = f(obs), act = f(act), rew = f(rew), ah = f(ah), ac = f(ac), ch = f(ch), cc = f(cc), lab = f(lab);
  std::int64_t total_t = 0, labelled_t = 0;
  if (labelled.numel() != E) {
    fail("stored replay buffer is inconsistent ({} episodes, {} label flags)", E, labelled.numel());
  }
  for (std::int64_t i = 0; i < E; ++i) {
    total_t += lengths[i].item<std::int64_t>();
    if (labelled[i].item<std::int64_t>() != 0) labelled_t += lengths[i].item<std::int64_t>();
  }
  const bool stored = ah.numel() > 0;
  if (obs.numel() != (total_t + E) * O || act.numel() != total_t * A || rew.numel() != total_t ||
      (stored && ah.numel() != (total_t + E) * lstm) || lab.numel() != labelled_t * A) {
    fail("stored replay buffer is inconsistent ({} episodes, {} transitions)", E, total_t);
  }
  std::deque<Episode> episodes;
  std::int64_t o = 0, a = 0, r = 0, s = 0, l = 0;
  auto slice = [](const torch::Tensor& t, std::int64_t offset, std::int64_t n) {
    const float* p = t.data_ptr<float>() + offset;
    return std::vector<float>(p, p + n);
  };
  for (std::int64_t i = 0; i < E; ++i) {
    Episode e;
    e.length = lengths[i].item<std::int64_t>();
    e.terminal = terminal[i].item<std::int64_t>() != 0;
    e.observations = slice(obs, o, (e.length + 1) * O);
    e.actions = slice(act, a, e.length * A);
    e.rewards = slice(rew, r, e.length);
    if (labelled[i].item<std::int64_t>() != 0) {
      e.labels = slice(lab, l, e.length * A);
      l += e.length * A;
    }
    if (stored) {
      const auto n = (e.length + 1) * lstm;
      e.actor_h = slice(ah, s, n);
      e.actor_c = slice(ac, s, n);
      e.critic_h = slice(ch, s, n);
      e.critic_c = slice(cc, s, n);
      s += n;
    }
    o += (e.length + 1) * O;
    a += e.length * A;
    r += e.length;
    e.validate(O, A, lstm);
    episodes.push_back(std::move(e));
  }
  episodes_ = std::move(episodes);
  rows_.clear();
  for (const auto& e : episodes_) cache_rows(e);
}

}  // namespace aorl::rl
