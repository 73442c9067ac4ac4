#include "aorl/rl/replay.hpp"

#include <gtest/gtest.h>

#include <map>

#include "aorl/core/error.hpp"

namespace aorl::rl {
namespace {

// An episode with recognisable values: o_t = (100 e + t, -t), a_t = 1000 e + t, r_{t+1} = -(t + 1).
Episode make_episode(int e, std::int64_t T, bool terminal = false, std::int64_t lstm = 0) {
  Episode ep;
  ep.length = T;
  ep.terminal = terminal;
  for (std::int64_t t = 0; t <= T; ++t) {
    ep.observations.push_back(static_cast<float>(100 * e + t));
    ep.observations.push_back(static_cast<float>(-t));
    if (t < T) {
      ep.actions.push_back(static_cast<float>(1000 * e + t));
      ep.rewards.push_back(static_cast<float>(-(t + 1)));
    }
    for (std::int64_t k = 0; k < lstm; ++k) {
      ep.actor_h.push_back(static_cast<float>(t + 0.1 * k));
      ep.actor_c.push_back(static_cast<float>(-t));
      ep.critic_h.push_back(static_cast<float>(2 * t));
      ep.critic_c.push_back(static_cast<float>(3 * t));
    }
  }
  return ep;
}

TEST(ReplayBuffer, WindowHoldsTheRightFrames) {
  ReplayBuffer buffer(2, 1, 10);
  buffer.add(make_episode(0, 30));
  buffer.add(make_episode(1, 30));
  auto b = buffer.make_batch({{1, 5}, {0, 0}}, 4, 3);
  ASSERT_EQ(b.inputs.sizes(), (std::vector<std::int64_t>{5, 2, 3}));
  ASSERT_EQ(b.actions.sizes(), (std::vector<std::int64_t>{4, 2, 1}));
  ASSERT_EQ(b.burn_in.sizes(), (std::vector<std::int64_t>{3, 2, 3}));
  for (int k = 0; k <= 4; ++k) {
    // Window 0: episode 1 from frame 5. x_t = (o_t, a_{t-1}).
    const int t = 5 + k;
    EXPECT_EQ(b.inputs[k][0][0].item<float>(), 100 + t);
    EXPECT_EQ(b.inputs[k][0][1].item<float>(), -t);
    EXPECT_EQ(b.inputs[k][0][2].item<float>(), 1000 + t - 1);
    if (k < 4) {
      EXPECT_EQ(b.actions[k][0][0].item<float>(), 1000 + t);
      EXPECT_EQ(b.rewards[k][0][0].item<float>(), -(t + 1));
      EXPECT_EQ(b.mask[k][0][0].item<float>(), 1.0F);
      EXPECT_EQ(b.terminal[k][0][0].item<float>(), 0.0F);
    }
  }
  // a_{-1} = 0 at the episode start.
  EXPECT_EQ(b.inputs[0][1][2].item<float>(), 0.0F);
  // Burn-in: frames 2, 3, 4 before window 0; window 1 starts at 0, so its burn-in is all padding.
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(b.burn_in[k][0][0].item<float>(), 100 + 2 + k);
    EXPECT_EQ(b.burn_in_keep[k][0][0].item<float>(), 1.0F);
    EXPECT_EQ(b.burn_in_keep[k][1][0].item<float>(), 0.0F);
    EXPECT_EQ(b.burn_in[k][1].abs().sum().item<float>(), 0.0F);
  }
  EXPECT_FALSE(b.actor_state.h.defined());
}

TEST(ReplayBuffer, InputsHoldTheLastCommandsWithACommandHistory) {
  ReplayBuffer buffer(2, 1, 10, 3);
  buffer.add(make_episode(1, 30));
  auto b = buffer.make_batch({{0, 1}}, 4, 2);
  ASSERT_EQ(b.inputs.sizes(), (std::vector<std::int64_t>{5, 1, 5}));
  ASSERT_EQ(b.burn_in.sizes(), (std::vector<std::int64_t>{2, 1, 5}));
  // x_t = (o_t, a_{t-1}, a_{t-2}, a_{t-3}), with zeros for commands before frame 0.
  auto command = [](int t) { return t < 0 ? 0.0F : static_cast<float>(1000 + t); };
  for (int k = 0; k <= 4; ++k) {
    const int t = 1 + k;
    EXPECT_EQ(b.inputs[k][0][0].item<float>(), 100 + t);
    for (int j = 1; j <= 3; ++j) EXPECT_EQ(b.inputs[k][0][1 + j].item<float>(), command(t - j)) << t << " " << j;
  }
  // Burn-in: the window starts at frame 1, so its first burn-in row is padding and the second is x_0 = (o_0, 0, 0, 0).
  EXPECT_EQ(b.burn_in[0][0].abs().sum().item<float>(), 0.0F);
  EXPECT_EQ(b.burn_in[1][0][0].item<float>(), 100.0F);
  EXPECT_EQ(b.burn_in[1][0].slice(0, 2).abs().sum().item<float>(), 0.0F);
  EXPECT_THROW(ReplayBuffer(2, 1, 10, 0), Error);
}

TEST(ReplayBuffer, InputsHoldTheSumOfTheCommandsWithTheIntegral) {
  ReplayBuffer buffer(2, 1, 10, 1, /*command_integral=*/true);
  buffer.add(make_episode(1, 30));
  auto b = buffer.make_batch({{0, 5}}, 4, 3);
  ASSERT_EQ(b.inputs.sizes(), (std::vector<std::int64_t>{5, 1, 4}));
  // x_t = (o_t, a_{t-1}, a_0 + ... + a_{t-1}) with a_t = 1000 + t: the sum is 1000 t + t (t - 1) / 2.
  auto sum = [](int t) { return static_cast<float>(1000 * t + t * (t - 1) / 2); };
  for (int k = 0; k <= 4; ++k) {
    const int t = 5 + k;
    EXPECT_EQ(b.inputs[k][0][2].item<float>(), 1000 + t - 1) << t;
    EXPECT_EQ(b.inputs[k][0][3].item<float>(), sum(t)) << t;
  }
  for (int k = 0; k < 3; ++k) EXPECT_EQ(b.burn_in[k][0][3].item<float>(), sum(2 + k)) << k;
  // From the episode start: the first input has no command and a zero sum; the window runs to the last frame.
  b = buffer.make_batch({{0, 27}}, 3, 0);
  EXPECT_EQ(b.inputs[3][0][3].item<float>(), sum(30));
  b = buffer.make_batch({{0, 0}}, 2, 2);
  EXPECT_EQ(b.inputs[0][0][3].item<float>(), 0.0F);
  EXPECT_EQ(b.inputs[1][0][3].item<float>(), 1000.0F);
}

// Windows late in an episode carry the averages of the whole episode before them, as the acting controller had them.
TEST(ReplayBuffer, InputsHoldTheLongMemoryAveragesFromTheEpisodeStart) {
  NetworkConfig n;
  n.observation_size = 2;
  n.action_size = 1;
  n.command_integral = true;
  n.input_memory = {3, 50};
  ReplayBuffer buffer(n, 10);
  const Episode e = make_episode(1, 40);
  buffer.add(e);
  const auto whole = buffer.make_batch({{0, 0}}, 40, 0);
  ASSERT_EQ(whole.inputs.sizes(), (std::vector<std::int64_t>{41, 1, 2 + 2 + 2 * 3}));
  // The same rows by hand: the commands as CommandHistory holds them, then InputMemory over the rows in order.
  CommandHistory history(n);
  InputMemory memory(n);
  std::vector<float> x(10);
  for (int t = 0; t <= 40; ++t) {
    x[0] = e.observations[2 * t];
    x[1] = e.observations[2 * t + 1];
    history.write(x.data() + 2);
    memory.apply(x.data());
    for (int k = 0; k < 10; ++k) EXPECT_EQ(whole.inputs[t][0][k].item<float>(), x[k]) << t << " " << k;
    if (t < 40) history.push(std::vector<float>{e.actions[t]});
  }
  // A window from frame 30 with 5 burn-in frames: the same rows, so the averages are not restarted at the window.
  const auto late = buffer.make_batch({{0, 30}}, 6, 5);
  EXPECT_TRUE(torch::equal(late.inputs, whole.inputs.slice(0, 30, 37)));
  EXPECT_TRUE(torch::equal(late.burn_in, whole.inputs.slice(0, 25, 30)));
  EXPECT_GT(whole.inputs[30][0].slice(0, 4).abs().min().item<float>(), 0.0F);
}

TEST(ReplayBuffer, BurnInIsLeftPaddedNearTheEpisodeStart) {
  ReplayBuffer buffer(2, 1, 10);
  buffer.add(make_episode(0, 20));
  auto b = buffer.make_batch({{0, 2}}, 3, 5);
  const float keep[] = {0, 0, 0, 1, 1};
  for (int k = 0; k < 5; ++k) EXPECT_EQ(b.burn_in_keep[k][0][0].item<float>(), keep[k]) << k;
  EXPECT_EQ(b.burn_in[3][0][0].item<float>(), 0.0F);  // o_0
  EXPECT_EQ(b.burn_in[4][0][0].item<float>(), 1.0F);  // o_1
}

TEST(ReplayBuffer, ShortAndTerminalEpisodesAreMasked) {
  ReplayBuffer buffer(2, 1, 10);
  buffer.add(make_episode(0, 3, /*terminal=*/true));
  EXPECT_EQ(buffer.valid_starts(5), 1);
  auto b = buffer.make_batch({{0, 0}}, 5, 0);
  const float mask[] = {1, 1, 1, 0, 0};
  const float terminal[] = {0, 0, 1, 0, 0};
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(b.mask[k][0][0].item<float>(), mask[k]) << k;
    EXPECT_EQ(b.terminal[k][0][0].item<float>(), terminal[k]) << k;
  }
  EXPECT_EQ(b.inputs[3][0][0].item<float>(), 3.0F);  // o_T is present (the next state of the last transition)
  EXPECT_EQ(b.inputs[4][0].abs().sum().item<float>(), 0.0F);
}

TEST(ShiftRewards, EachTransitionCarriesTheRewardFramesLater) {
  // make_episode's action size is 1 and its observation size 2; two stored LSTM units.
  const Episode e = make_episode(0, 6, /*terminal=*/true, /*lstm=*/2);
  const Episode s = shift_rewards(e, 2);
  EXPECT_NO_THROW(s.validate(2, 1, 2));
  ASSERT_EQ(s.length, 4);
  EXPECT_TRUE(s.terminal);
  EXPECT_EQ(s.rewards, (std::vector<float>{-3, -4, -5, -6}));  // r_{t+3} for t = 0..3; the last one terminal's
  EXPECT_EQ(s.actions, (std::vector<float>{0, 1, 2, 3}));
  EXPECT_EQ(s.observations, std::vector<float>(e.observations.begin(), e.observations.begin() + 2 * 5));
  EXPECT_EQ(s.critic_c, std::vector<float>(e.critic_c.begin(), e.critic_c.begin() + 2 * 5));
  // No shift is the episode itself; an episode not longer than the shift leaves nothing.
  const Episode same = shift_rewards(e, 0);
  EXPECT_EQ(same.rewards, e.rewards);
  EXPECT_EQ(same.observations, e.observations);
  const Episode none = shift_rewards(e, 6);
  EXPECT_EQ(none.length, 0);
  EXPECT_FALSE(none.terminal);
  EXPECT_NO_THROW(none.validate(2, 1, 2));
  EXPECT_THROW(shift_rewards(e, -1), Error);
}

TEST(ReplayBuffer, SamplingIsUniformOverValidStartsAndSeeded) {
  ReplayBuffer buffer(2, 1, 10);
  buffer.add(make_episode(0, 12));  // 12 - 4 + 1 = 9 starts
  buffer.add(make_episode(1, 6));   // 3 starts
  buffer.add(make_episode(2, 2));   // shorter than l: 1 start
  ASSERT_EQ(buffer.valid_starts(4), 13);
  Rng rng(42);
  std::map<std::pair<std::size_t, std::int64_t>, int> counts;
  const int draws = 200, n = 64;
  for (int i = 0; i < draws; ++i) {
    auto b = buffer.sample(n, 4, 0, rng);
    for (int k = 0; k < n; ++k) {
      const auto e = b.episode[static_cast<std::size_t>(k)];
      const auto s = b.start[static_cast<std::size_t>(k)];
      ASSERT_LE(s + 4, std::max<std::int64_t>(4, buffer.episode(e).length));
      ++counts[{e, s}];
    }
  }
  // Every one of the 13 starts occurs, each with frequency 1/13 within a generous 5-sigma band.
  ASSERT_EQ(counts.size(), 13U);
  const double expected = draws * n / 13.0;
  const double sigma = std::sqrt(expected * (1.0 - 1.0 / 13.0));
  for (const auto& [key, c] : counts) EXPECT_NEAR(c, expected, 5.0 * sigma);
  // The same seed gives the same windows.
  Rng a(7), b(7);
  auto x = buffer.sample(16, 4, 2, a), y = buffer.sample(16, 4, 2, b);
  EXPECT_EQ(x.start, y.start);
  EXPECT_EQ(x.episode, y.episode);
  EXPECT_TRUE(torch::equal(x.inputs, y.inputs));
}

TEST(ReplayBuffer, CapacityDropsTheOldestEpisode) {
  ReplayBuffer buffer(2, 1, 2);
  buffer.add(make_episode(0, 5));
  buffer.add(make_episode(1, 5));
  buffer.add(make_episode(2, 5));
  ASSERT_EQ(buffer.size(), 2U);
  EXPECT_EQ(buffer.episode(0).observations[0], 100.0F);
  EXPECT_EQ(buffer.transitions(), 10);
}

TEST(ReplayBuffer, StoredStatesAreReturnedForTheWindowStart) {
  ReplayBuffer buffer(2, 1, 4);
  buffer.add(make_episode(0, 10, false, 3));
  ASSERT_TRUE(buffer.has_stored_states());
  auto b = buffer.make_batch({{0, 4}, {0, 0}}, 3, 0);
  ASSERT_TRUE(b.actor_state.h.defined());
  EXPECT_FLOAT_EQ(b.actor_state.h[0][1].item<float>(), 4.1F);
  EXPECT_EQ(b.actor_state.c[0][0].item<float>(), -4.0F);
  EXPECT_EQ(b.critic_state.h[0][0].item<float>(), 8.0F);
  EXPECT_EQ(b.critic_state.c[1][0].item<float>(), 0.0F);
}

TEST(ReplayBuffer, RejectsInconsistentEpisodes) {
  ReplayBuffer buffer(2, 1, 4);
  auto e = make_episode(0, 5);
  e.rewards.pop_back();
  EXPECT_THROW(buffer.add(e), Error);
  ReplayBuffer other(3, 1, 4);
  EXPECT_THROW(other.add(make_episode(0, 5)), Error);
}

// `buffer` saved under "r/" and loaded into `copy` (by default an empty buffer of sizes (2, 1, 4)); `in` keeps the
// archive read.
ReplayBuffer round_trip(const ReplayBuffer& buffer, torch::serialize::InputArchive& in,
                        ReplayBuffer copy = ReplayBuffer(2, 1, 4)) {
  torch::serialize::OutputArchive out;
  buffer.save(out, "r/");
  std::stringstream stream;
  out.save_to(stream);
  in.load_from(stream);
  copy.load(in, "r/");
  return copy;
}

TEST(ReplayBuffer, SaveLoadRoundTrip) {
  ReplayBuffer buffer(2, 1, 4);
  buffer.add(make_episode(0, 7, true, 2));
  buffer.add(make_episode(1, 4, false, 2));
  torch::serialize::InputArchive in;
  const ReplayBuffer copy = round_trip(buffer, in);
  ASSERT_EQ(copy.size(), 2U);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(copy.episode(i).length, buffer.episode(i).length);
    EXPECT_EQ(copy.episode(i).terminal, buffer.episode(i).terminal);
    EXPECT_EQ(copy.episode(i).observations, buffer.episode(i).observations);
    EXPECT_EQ(copy.episode(i).actions, buffer.episode(i).actions);
    EXPECT_EQ(copy.episode(i).rewards, buffer.episode(i).rewards);
    EXPECT_EQ(copy.episode(i).critic_c, buffer.episode(i).critic_c);
  }
  ReplayBuffer wrong(3, 1, 4);
  EXPECT_THROW(wrong.load(in, "r/"), Error);
}

// With rows that span the episode (here the command integral) the buffer keeps each episode's rows: they follow
// their episode when the oldest is dropped and when the buffer is saved and loaded.
TEST(ReplayBuffer, RowsOfWholeEpisodesFollowTheirEpisodes) {
  ReplayBuffer buffer(2, 1, 2, 1, /*command_integral=*/true);
  for (int e = 0; e < 3; ++e) buffer.add(make_episode(e, 8 + e));
  ReplayBuffer expected(2, 1, 2, 1, /*command_integral=*/true);
  for (int e = 1; e < 3; ++e) expected.add(make_episode(e, 8 + e));
  const std::vector<WindowRef> windows{{0, 4}, {1, 7}, {1, 0}};
  const auto batch = buffer.make_batch(windows, 3, 2);
  EXPECT_TRUE(torch::equal(batch.inputs, expected.make_batch(windows, 3, 2).inputs));
  EXPECT_EQ(batch.inputs[0][1][3].item<float>(), 2000.0F * 7 + 7 * 6 / 2);  // episode 2's sum at frame 7
  torch::serialize::InputArchive in;
  const ReplayBuffer copy = round_trip(buffer, in, ReplayBuffer(2, 1, 2, 1, /*command_integral=*/true));
  const auto loaded = copy.make_batch(windows, 3, 2);
  EXPECT_TRUE(torch::equal(loaded.inputs, batch.inputs));
  EXPECT_TRUE(torch::equal(loaded.burn_in, batch.burn_in));
}

// The teacher's labels (RdpgConfig::dagger): in the batches where an episode has them (its commands elsewhere), kept
// aligned by a reward shift, and saved with the buffer, episodes without them included.
TEST(ReplayBuffer, LabelsReachTheBatchesAndRoundTrip) {
  ReplayBuffer buffer(2, 1, 4);
  Episode labelled = make_episode(0, 12);
  for (std::int64_t t = 0; t < 12; ++t) labelled.labels.push_back(static_cast<float>(-500 - t));
  buffer.add(labelled);
  buffer.add(make_episode(1, 9));
  const auto b = buffer.make_batch({{0, 3}, {1, 2}}, 4, 0);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(b.labels[k][0][0].item<float>(), -500.0F - static_cast<float>(3 + k)) << k;
    EXPECT_EQ(b.labels[k][1][0].item<float>(), b.actions[k][1][0].item<float>()) << k;
  }
  const Episode shifted = shift_rewards(labelled, 2);
  ASSERT_EQ(shifted.labels.size(), 10U);
  EXPECT_EQ(shifted.labels[9], -509.0F);
  Episode bad = labelled;
  bad.labels.pop_back();
  EXPECT_THROW(buffer.add(bad), Error);

  torch::serialize::InputArchive in;
  const ReplayBuffer copy = round_trip(buffer, in);
  ASSERT_EQ(copy.size(), 2U);
  EXPECT_EQ(copy.episode(0).labels, labelled.labels);
  EXPECT_TRUE(copy.episode(1).labels.empty());
}

}  // namespace
}  // namespace aorl::rl
