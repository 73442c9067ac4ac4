#include "aorl/rl/checkpoint.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <limits>
#include <random>

#include "aorl/control/integrator.hpp"
#include "aorl/control/residual_env.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/rl/export.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg.hpp"
#include "aorl/rl/toy_environment.hpp"

namespace aorl::rl {
namespace {

namespace fs = std::filesystem;

ToyEnvironmentParams toy() {
  ToyEnvironmentParams p;
  p.axes = 2;
  p.lag_frames = 2;
  p.episode_length = 40;
  p.vibrations = {{0, 25.0, 0.5}, {1, 40.0, 0.3}};
  p.runaway_lambda_d = 3.0;
  return p;
}

RdpgConfig small(std::int64_t episodes) {
  RdpgConfig c;
  c.lstm_size = 8;
  c.hidden_size = 8;
  c.batch_size = 4;
  c.sequence_length = 6;
  c.burn_in = 4;
  c.warmup_episodes = 2;
  c.train_steps_per_episode = 4;
  c.actor_lr = 1e-3;
  c.episodes = episodes;
  c.checkpoint_every = 1;
  c.pretrain_steps = 3;
  c.integrator_episodes = 1;
  c.critic_warmup_steps = 2;
  c.terminate_on_runaway = true;
  c.eval_every = 2;
  c.seed = 5;
  return c;
}

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("aorl_rl_test_" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

void expect_same_parameters(torch::nn::Module& a, torch::nn::Module& b, int line = 0) {
  auto pa = a.parameters(), pb = b.parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pa[i], pb[i])) << i << " line " << line;
}

TEST(Checkpoint, RoundTripRestoresEverything) {
  TempDir dir;
  ToyEnvironment env(toy());
  Rdpg a(small(3), env);
  for (int k = 0; k < 3; ++k) a.train_episode();
  a.save_checkpoint(dir.path() / "c.pt");

  auto other = small(3);
  other.seed = 99;  // different initial networks and streams, all overwritten by the checkpoint
  ToyEnvironment env_b(toy());
  Rdpg b(other, env_b);
  b.load_checkpoint(dir.path() / "c.pt");
  expect_same_parameters(*a.actor, *b.actor);
  expect_same_parameters(*a.critic, *b.critic);
  expect_same_parameters(*a.target_actor, *b.target_actor);
  expect_same_parameters(*a.target_critic, *b.target_critic);
  EXPECT_EQ(b.counters.episode, 3);
  EXPECT_EQ(b.counters.iterations, a.counters.iterations);
  EXPECT_EQ(b.counters.train_steps, a.counters.train_steps);
  EXPECT_TRUE(b.counters.pretrained);
  ASSERT_EQ(b.replay.size(), a.replay.size());
  EXPECT_EQ(b.replay.episode(1).observations, a.replay.episode(1).observations);
  ASSERT_EQ(b.log.size(), 3U);
  EXPECT_EQ(episode_log_row(b.log[2]), episode_log_row(a.log[2]));
  // Random streams and optimizer moments: the next step is identical.
  auto batch_a = a.sample();
  auto batch_b = b.sample();
  EXPECT_TRUE(torch::equal(batch_a.inputs, batch_b.inputs));
  a.update(batch_a);
  b.update(batch_b);
  expect_same_parameters(*a.actor, *b.actor);
  expect_same_parameters(*a.critic, *b.critic);
}

// A command history other than the checkpoint's is an error (the architecture line). So is a checkpoint whose run
// used a removed option (its configuration sets a removed key to other than its old default): the error names the
// file, the key and its value; at the old defaults the header passes.
TEST(Checkpoint, ResumeMustKeepTheCommandHistoryAndRefusesRemovedOptions) {
  TempDir dir;
  auto c = small(3);
  ToyEnvironment env(toy());
  Rdpg a(c, env);
  for (int k = 0; k < 2; ++k) a.train_episode();
  a.save_checkpoint(dir.path() / "run.pt");
  auto message = [&](const RdpgConfig& cfg, const fs::path& file) {
    ToyEnvironment e(toy());
    Rdpg r(cfg, e);
    try {
      r.load_checkpoint(file);
    } catch (const Error& err) {
      return std::string(err.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(c, dir.path() / "run.pt"), "no error");
  auto history = c;
  history.command_history = 2;
  EXPECT_NE(message(history, dir.path() / "run.pt").find("hist=2"), std::string::npos)
      << message(history, dir.path() / "run.pt");
  // Headers as an earlier version wrote them (the rest of the file left out: the header is checked first).
  auto old_header = [&](const std::string& removed_keys, const std::string& name) {
    torch::serialize::OutputArchive archive;
    const std::string config = c.to_toml() + removed_keys;
    write_header(archive, {kCheckpointKind, kCheckpointFormatVersion, a.network.describe(), config});
    save_archive(archive, dir.path() / name);
    return dir.path() / name;
  };
  const auto twin = message(c, old_header("twin_critics = true\nreward_shift = 0\n", "twin.pt"));
  EXPECT_NE(twin.find("twin.pt"), std::string::npos) << twin;
  EXPECT_NE(twin.find("rdpg.twin_critics = true: this option was removed"), std::string::npos) << twin;
  const auto shifted = message(c, old_header("twin_critics = false\nreward_shift = 1\n", "shift.pt"));
  EXPECT_NE(shifted.find("rdpg.reward_shift = 1: this option was removed"), std::string::npos) << shifted;
  const auto defaults = message(c, old_header("twin_critics = false\nreward_shift = 0\ncritic_head = \"mlp\"\n",
                                              "defaults.pt"));
  EXPECT_NE(defaults.find("cannot load 'actor'"), std::string::npos) << defaults;  // past the header
}

TEST(Checkpoint, SameSeedGivesABitIdenticalPolicy) {
  ToyEnvironment env_a(toy()), env_b(toy());
  Rdpg a(small(4), env_a), b(small(4), env_b);
  a.train();
  b.train();
  expect_same_parameters(*a.actor, *b.actor);
  ASSERT_EQ(a.log.size(), b.log.size());
  EXPECT_EQ(a.log.back().rms_lambda_d, b.log.back().rms_lambda_d);
  EXPECT_EQ(a.log.back().critic_loss, b.log.back().critic_loss);
}

// `resumed` (its output folder `dir`) ended as the uninterrupted run `straight`: the same networks, the same log, and
// each episode once in dir/train_log.csv.
void expect_the_same_run(Rdpg& straight, Rdpg& resumed, const fs::path& dir) {
  expect_same_parameters(*straight.actor, *resumed.actor);
  expect_same_parameters(*straight.critic, *resumed.critic);
  expect_same_parameters(*straight.target_actor, *resumed.target_actor);
  ASSERT_EQ(straight.log.size(), resumed.log.size());
  for (std::size_t i = 0; i < straight.log.size(); ++i) {
    EXPECT_EQ(straight.log[i].rms_lambda_d, resumed.log[i].rms_lambda_d) << i;
    EXPECT_EQ(straight.log[i].critic_loss, resumed.log[i].critic_loss) << i;
    EXPECT_EQ(straight.log[i].train_steps, resumed.log[i].train_steps) << i;
    EXPECT_EQ(straight.log[i].eval_rms_lambda_d, resumed.log[i].eval_rms_lambda_d) << i;
  }
  std::ifstream csv(dir / "train_log.csv");
  std::size_t lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 1 + straight.log.size());
}

// With the paper's state and with a command history (whose replay windows are wider than the paper's).
class Resume : public ::testing::TestWithParam<std::int64_t> {
 protected:
  RdpgConfig config(std::int64_t episodes) const {
    RdpgConfig c = small(episodes);
    c.command_history = GetParam();
    return c;
  }
};

TEST_P(Resume, GivesTheSameResultAsAnUninterruptedRun) {
  TempDir dir;
  ToyEnvironment env_a(toy());
  Rdpg a(config(5), env_a);
  a.train({dir.path() / "straight", false, {}, {}});

  {
    ToyEnvironment env(toy());
    auto interrupted = config(5);
    interrupted.episodes = 3;  // stops after episode 3, as a killed run would after its last checkpoint
    Rdpg first(interrupted, env);
    first.train({dir.path() / "resumed", false, {}, {}});
  }
  ToyEnvironment env_c(toy());
  Rdpg c(config(5), env_c);
  c.train({dir.path() / "resumed", true, {}, {}});
  EXPECT_EQ(c.counters.episode, 5);
  expect_the_same_run(a, c, dir.path() / "resumed");
  // The final policies are the same.
  auto pa = RlPolicy::load(dir.path() / "straight" / "policy");
  auto pc = RlPolicy::load(dir.path() / "resumed" / "policy");
  expect_same_parameters(*pa.actor(), *pc.actor());
}

INSTANTIATE_TEST_SUITE_P(Checkpoint, Resume, ::testing::Values(1, 3));

// A stop during the actor pre-training (which may run for minutes) ends training at once; the resumed run does that
// episode's learning, from the start of the pre-training, and ends as an uninterrupted run.
TEST(Checkpoint, AStopDuringThePreTrainingResumesAsAnUninterruptedRun) {
  TempDir dir;
  auto c = small(4);
  c.pretrain_steps = 40;
  ToyEnvironment env_a(toy());
  Rdpg a(c, env_a);
  a.train({dir.path() / "straight", false, {}, {}});
  {
    ToyEnvironment env(toy());
    Rdpg first(c, env);
    int polls = 0;  // one after episode 0, then one per pre-training step: stopped after 9 of its 40 steps
    EXPECT_FALSE(first.train({dir.path() / "resumed", false, {}, [&polls] { return ++polls > 10; }}));
    EXPECT_EQ(polls, 11);
    EXPECT_EQ(first.counters.episode, 2);
    EXPECT_TRUE(first.counters.learning_pending);
    EXPECT_FALSE(first.counters.pretrained);
    EXPECT_EQ(first.counters.train_steps, 0);
    EXPECT_FALSE(first.actor_learned());
  }
  // The actor is still its random initialization: no policy is written (the checkpoint is).
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "resumed" / "checkpoint.pt"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "resumed" / "policy"));
  ToyEnvironment env_c(toy());
  Rdpg r(c, env_c);
  EXPECT_TRUE(r.train({dir.path() / "resumed", true, {}, {}}));
  EXPECT_FALSE(r.counters.learning_pending);
  expect_the_same_run(a, r, dir.path() / "resumed");  // the stopped episode once in its log file
}

// dagger: the teacher's labels travel in the checkpoint's replay buffer, and a resumed run labels, fits and ends as
// an uninterrupted one.
TEST(Checkpoint, ADaggerRunResumesAsAnUninterruptedRun) {
  TempDir dir;
  auto config = [](std::int64_t episodes) {
    auto c = small(episodes);
    c.teacher = Teacher::kPredictive;
    c.dagger = true;
    c.integrator_episodes = c.warmup_episodes;
    return c;
  };
  ToyEnvironment env_a(toy());
  Rdpg a(config(5), env_a);
  a.teacher = std::make_unique<control::Integrator>(0.6);
  a.train({dir.path() / "straight", false, {}, {}});
  {
    ToyEnvironment env(toy());
    Rdpg first(config(3), env);
    first.teacher = std::make_unique<control::Integrator>(0.6);
    first.train({dir.path() / "resumed", false, {}, {}});
  }
  ToyEnvironment env_c(toy());
  Rdpg c(config(5), env_c);
  c.teacher = std::make_unique<control::Integrator>(0.6);
  c.train({dir.path() / "resumed", true, {}, {}});
  expect_the_same_run(a, c, dir.path() / "resumed");
  ASSERT_EQ(c.replay.size(), a.replay.size());
  for (std::size_t i = 0; i < a.replay.size(); ++i) {
    EXPECT_FALSE(c.replay.episode(i).labels.empty()) << i;
    EXPECT_EQ(c.replay.episode(i).labels, a.replay.episode(i).labels) << i;
  }
  for (std::size_t i = 0; i < a.log.size(); ++i) EXPECT_EQ(a.log[i].actor_loss, c.log[i].actor_loss) << i;
}

// A stop during a DAgger round (2000 steps may take minutes) ends training at once; the resumed run does that
// round again from its start and ends as an uninterrupted run.
TEST(Checkpoint, AStopDuringADaggerRoundResumesAsAnUninterruptedRun) {
  TempDir dir;
  auto c = small(5);
  c.teacher = Teacher::kPredictive;
  c.dagger = true;
  c.integrator_episodes = c.warmup_episodes;
  c.dagger_lr = 3e-3;
  ToyEnvironment env_a(toy());
  Rdpg a(c, env_a);
  a.teacher = std::make_unique<control::Integrator>(0.6);
  a.train({dir.path() / "straight", false, {}, {}});
  {
    ToyEnvironment env(toy());
    Rdpg first(c, env);
    first.teacher = std::make_unique<control::Integrator>(0.6);
    // polls: 1 after episode 0; episode 1: 3 pre-training, 4 DAgger steps, 1 after it (2-9); episode 2: 10-14;
    // episode 3's round: stopped at its second step (poll 16)
    int polls = 0;
    EXPECT_FALSE(first.train({dir.path() / "resumed", false, {}, [&polls] { return ++polls > 15; }}));
    EXPECT_EQ(polls, 16);
    EXPECT_EQ(first.counters.episode, 4);
    EXPECT_TRUE(first.counters.learning_pending);
    EXPECT_TRUE(first.counters.pretrained);
    EXPECT_EQ(first.counters.dagger_steps, 8);  // the rounds of episodes 1 and 2
  }
  ToyEnvironment env_c(toy());
  Rdpg r(c, env_c);
  r.teacher = std::make_unique<control::Integrator>(0.6);
  EXPECT_TRUE(r.train({dir.path() / "resumed", true, {}, {}}));
  EXPECT_FALSE(r.counters.learning_pending);
  expect_the_same_run(a, r, dir.path() / "resumed");
  for (std::size_t i = 0; i < a.log.size(); ++i) EXPECT_EQ(a.log[i].actor_loss, r.log[i].actor_loss) << i;
  EXPECT_EQ(a.counters.dagger_steps, 16);
  EXPECT_EQ(r.counters.dagger_steps, 16);
}

// bc_target = "initial_actor": the frozen initial actor is in the checkpoint; a run that asks for one cannot resume
// a checkpoint whose run kept none.
TEST(Checkpoint, TheInitialActorOfTheCloningTermRoundTrips) {
  TempDir dir;
  auto c = small(3);
  c.bc_weight = 0.5;
  c.bc_target = BcTarget::kInitialActor;
  ToyEnvironment env(toy());
  Rdpg a(c, env);
  for (int k = 0; k < 3; ++k) a.train_episode();
  ASSERT_TRUE(a.reference_actor);
  a.save_checkpoint(dir.path() / "reference.pt");
  ToyEnvironment env_b(toy());
  Rdpg b(c, env_b);
  b.load_checkpoint(dir.path() / "reference.pt");
  ASSERT_TRUE(b.reference_actor);
  expect_same_parameters(*a.reference_actor, *b.reference_actor);
  auto plain = small(3);
  Rdpg p(plain, env);
  for (int k = 0; k < 3; ++k) p.train_episode();
  p.save_checkpoint(dir.path() / "plain.pt");
  Rdpg q(c, env_b);
  try {
    q.load_checkpoint(dir.path() / "plain.pt");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("kept no initial actor"), std::string::npos) << e.what();
  }
}

// policy_best/ holds the actor of the lowest logged evaluation: evaluated again, it gives that RMS exactly.
TEST(Checkpoint, BestPolicyIsTheBestEvaluatedOne) {
  TempDir dir;
  ToyEnvironment env(toy());
  auto config = small(16);
  config.eval_every = 1;
  Rdpg learner(config, env);
  learner.train({dir.path(), false, {}, {}});
  double best = -1.0;
  std::int64_t evaluations = 0;
  for (const auto& row : learner.log) {
    if (row.eval_rms_lambda_d < 0.0) continue;
    ++evaluations;
    if (best < 0.0 || row.eval_rms_lambda_d < best) best = row.eval_rms_lambda_d;
  }
  ASSERT_GE(evaluations, 2);
  auto policy = RlPolicy::load(dir.path() / "policy_best");
  const EvaluationRms again = evaluate(env, policy, learner.eval_seeds(), 0);
  EXPECT_EQ(again.rms, best);
  EXPECT_NE(learner.log.back().eval_rms_lambda_d, best) << "the last evaluation was the best: nothing is tested";
}

// The best and the milestones of a log, with evaluations only on some episodes and a scenario change at episode 3.
TEST(EpisodeLogs, BestAndFirstBelowCountFromTheGivenEpisode) {
  std::vector<EpisodeLog> log(6);
  const double rms[] = {-1.0, 0.10, 0.30, 0.25, -1.0, 0.20};
  const double settled[] = {-1.0, 0.08, 0.28, 0.22, -1.0, 0.15};
  for (std::size_t k = 0; k < log.size(); ++k) {
    log[k].episode = static_cast<std::int64_t>(k);
    log[k].eval_rms_lambda_d = rms[k];
    log[k].eval_settled_rms_lambda_d = settled[k];
  }
  EXPECT_EQ(best_evaluated(log)->episode, 1);
  EXPECT_EQ(best_evaluated(log, 3)->episode, 5);
  EXPECT_EQ(best_evaluated(log, 6), nullptr);
  EXPECT_EQ(first_evaluated_below(log, 0.26, false)->episode, 1);
  EXPECT_EQ(first_evaluated_below(log, 0.26, false, 2)->episode, 3);
  EXPECT_EQ(first_evaluated_below(log, 0.21, false, 2)->episode, 5);
  EXPECT_EQ(first_evaluated_below(log, 0.25, false, 2)->episode, 5);  // 0.25 equals the target: not below it
  EXPECT_EQ(first_evaluated_below(log, 0.20, true, 2)->episode, 5);  // settled 0.15; unsettled 0.20 is not below 0.19
  EXPECT_EQ(first_evaluated_below(log, 0.19, false, 2), nullptr);
  EXPECT_EQ(first_evaluated_below(log, 0.05, true), nullptr);  // the unevaluated rows (-1) never count
}

// During the warm-up the actor is its random initialization: it is not evaluated (its RMS means nothing and must not
// become policy_best); the first evaluation follows the pre-training or the first training steps.
TEST(Checkpoint, NoEvaluationBeforeTheActorIsSet) {
  for (const std::int64_t pretrain_steps : {std::int64_t{0}, std::int64_t{3}}) {
    ToyEnvironment env(toy());
    auto config = small(4);
    config.eval_every = 1;
    config.warmup_episodes = 3;
    config.pretrain_steps = pretrain_steps;
    Rdpg learner(config, env);
    learner.train({});
    ASSERT_EQ(learner.log.size(), 4u);
    EXPECT_LT(learner.log[0].eval_rms_lambda_d, 0.0) << "pretrain_steps " << pretrain_steps;
    EXPECT_LT(learner.log[1].eval_rms_lambda_d, 0.0) << "pretrain_steps " << pretrain_steps;
    EXPECT_GT(learner.log[2].eval_rms_lambda_d, 0.0) << "pretrain_steps " << pretrain_steps;  // warm: trained
    EXPECT_GT(learner.log[3].eval_rms_lambda_d, 0.0) << "pretrain_steps " << pretrain_steps;
  }
}

TEST(Checkpoint, BadFilesAreClearErrors) {
  TempDir dir;
  ToyEnvironment env(toy());
  Rdpg a(small(2), env);
  a.train_episode();
  const auto good = dir.path() / "good.pt";
  a.save_checkpoint(good);

  auto expect_error = [&](const fs::path& file, const std::string& needle) {
    ToyEnvironment e(toy());
    Rdpg b(small(2), e);
    try {
      b.load_checkpoint(file);
      ADD_FAILURE() << "no error for " << file;
    } catch (const Error& err) {
      EXPECT_NE(std::string(err.what()).find(needle), std::string::npos) << err.what();
    }
  };
  // Missing, truncated, garbage.
  expect_error(dir.path() / "missing.pt", "no such file");
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir.path() / "truncated.pt", std::ios::binary).write(bytes.data(), bytes.size() / 2);
    std::ofstream(dir.path() / "garbage.pt", std::ios::binary) << "not a checkpoint";
  }
  expect_error(dir.path() / "truncated.pt", "not a readable aorl archive");
  expect_error(dir.path() / "garbage.pt", "not a readable aorl archive");
  // The whole file's checksum (the zip comment "aorl-crc32:XXXXXXXX") is checked before torch reads any byte: one
  // flipped byte in the middle, or a file without the comment (torch's own output), is refused.
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 100u);
    EXPECT_EQ(bytes.substr(bytes.size() - 19, 11), "aorl-crc32:");
    std::string flipped = bytes;
    flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x01);
    std::ofstream(dir.path() / "flipped.pt", std::ios::binary) << flipped;
    std::string bare = bytes.substr(0, bytes.size() - 19);
    bare[bare.size() - 2] = 0;
    std::ofstream(dir.path() / "bare.pt", std::ios::binary) << bare;
  }
  expect_error(dir.path() / "flipped.pt",
               "flipped.pt: not a readable aorl archive: its bytes do not match their checksum");
  expect_error(dir.path() / "bare.pt", "bare.pt: not a readable aorl archive: no aorl checksum at its end");
  // Another architecture.
  {
    ToyEnvironment e(toy());
    auto c = small(2);
    c.lstm_size = 16;
    Rdpg wide(c, e);
    EXPECT_THROW(wide.load_checkpoint(good), Error);
  }
  // Another format version, another kind, and a header that lies about the architecture.
  {
    torch::serialize::OutputArchive archive;
    write_header(archive, {kCheckpointKind, kCheckpointFormatVersion + 1, a.network.describe(), ""});
    save_archive(archive, dir.path() / "future.pt");
  }
  expect_error(dir.path() / "future.pt", "format version");
  a.save_policy(dir.path() / "policy");
  expect_error(dir.path() / "policy" / kPolicyFile, "expected 'rdpg-checkpoint'");
  EXPECT_THROW(RlPolicy::load(good), Error);
  {
    auto lie = a.network;
    lie.lstm_size = 4;
    torch::serialize::OutputArchive archive;
    write_header(archive, {kPolicyKind, kPolicyFormatVersion, lie.describe(), ""});
    torch::serialize::OutputArchive sub;
    a.actor->save(sub);
    archive.write("actor", sub);
    save_archive(archive, dir.path() / "lie.pt");
    EXPECT_THROW(RlPolicy::load(dir.path() / "lie.pt"), Error);
  }
  // The good file still loads after all that.
  ToyEnvironment e(toy());
  Rdpg b(small(2), e);
  EXPECT_NO_THROW(b.load_checkpoint(good));
}

// A NaN weight flew open loop as if it were the policy, and a NaN checkpoint resumed into a NaN policy; weights changed
// after they were written loaded silently.
TEST(Checkpoint, NonFiniteAndCorruptWeightsAreErrorsNamingTheFile) {
  TempDir dir;
  ToyEnvironment env(toy());
  Rdpg a(small(2), env);
  a.train_episode();
  a.save_policy(dir.path() / "good");
  const fs::path good = dir.path() / "good" / kPolicyFile;
  EXPECT_NO_THROW(RlPolicy::load(good));

  auto error_of = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  // Weights other than those the checksum was taken of.
  torch::serialize::InputArchive written;
  written.load_from(good.string());
  c10::IValue sum;
  ASSERT_TRUE(written.try_read("aorl.crc32.actor", sum));
  Actor changed(a.network);
  {
    torch::NoGradGuard no_grad;
    for (auto& p : changed->parameters()) p.copy_(torch::zeros_like(p));
    torch::serialize::OutputArchive archive;
    write_header(archive, {kPolicyKind, kPolicyFormatVersion, a.network.describe(), ""});
    torch::serialize::OutputArchive sub;
    changed->save(sub);
    archive.write("actor", sub);
    archive.write("aorl.crc32.actor", sum);
    save_archive(archive, dir.path() / "flipped.pt");
  }
  std::string why = error_of([&] { RlPolicy::load(dir.path() / "flipped.pt"); });
  EXPECT_NE(why.find("flipped.pt: the 'actor' weights do not match their checksum"), std::string::npos) << why;

  // A NaN weight, in a file without a checksum (as written before them, or by hand).
  {
    torch::NoGradGuard no_grad;
    changed->parameters()[0].view(-1)[3] = std::numeric_limits<float>::quiet_NaN();
    torch::serialize::OutputArchive archive;
    write_header(archive, {kPolicyKind, kPolicyFormatVersion, a.network.describe(), ""});
    torch::serialize::OutputArchive sub;
    changed->save(sub);
    archive.write("actor", sub);
    save_archive(archive, dir.path() / "nan.pt");
  }
  why = error_of([&] { RlPolicy::load(dir.path() / "nan.pt"); });
  EXPECT_NE(why.find("nan.pt: 'actor' parameter"), std::string::npos) << why;
  EXPECT_NE(why.find("non-finite"), std::string::npos) << why;

  // A diverged learner: its checkpoint does not resume and its policy is not written.
  {
    torch::NoGradGuard no_grad;
    a.actor->parameters()[1].view(-1)[0] = std::numeric_limits<float>::infinity();
  }
  a.save_checkpoint(dir.path() / "diverged.pt");
  ToyEnvironment e(toy());
  Rdpg b(small(2), e);
  why = error_of([&] { b.load_checkpoint(dir.path() / "diverged.pt"); });
  EXPECT_NE(why.find("diverged.pt: 'actor' parameter"), std::string::npos) << why;
  why = error_of([&] { a.save_policy(dir.path() / "diverged"); });
  EXPECT_NE(why.find("not written"), std::string::npos) << why;
  EXPECT_FALSE(fs::exists(dir.path() / "diverged" / kPolicyFile));
}

// rdpg.init_policy starts the actor and its target from a saved policy (e.g. trained in simulation, to be fine-tuned
// on a bench) in place of the integrator pre-training; a policy of another architecture is a clear error, and a resumed
// run does not read the file again.
TEST(Checkpoint, InitPolicyStartsTheActorFromAPolicy) {
  TempDir dir;
  ToyEnvironment env(toy());
  Rdpg a(small(3), env);
  for (int k = 0; k < 3; ++k) a.train_episode();
  a.save_policy(dir.path() / "p");

  auto c = small(3);
  c.seed = 99;                     // other initial networks: all the actor's come from the policy
  c.critic_warmup_steps = 1000;    // the actor is not trained in these episodes ...
  c.init_policy = (dir.path() / "p").string();
  ToyEnvironment env_b(toy());
  Rdpg b(c, env_b);
  b.train_episode();  // the first episode loads the policy, before collecting
  expect_same_parameters(*a.actor, *b.actor);
  expect_same_parameters(*a.actor, *b.target_actor);
  EXPECT_TRUE(b.counters.pretrained);
  for (int k = 0; k < 2; ++k) b.train_episode();
  expect_same_parameters(*a.actor, *b.actor);  // ... nor pre-trained to the integrator after the warm-up
  EXPECT_NE(b.config.to_toml().find("init_policy = \"" + c.init_policy + "\""), std::string::npos);

  auto expect_error = [&](RdpgConfig config, const std::string& needle) {
    ToyEnvironment e(toy());
    try {
      Rdpg bad(config, e);
      bad.train_episode();
      ADD_FAILURE() << "no error for " << config.init_policy;
    } catch (const Error& err) {
      EXPECT_NE(std::string(err.what()).find("rdpg.init_policy"), std::string::npos) << err.what();
      EXPECT_NE(std::string(err.what()).find(needle), std::string::npos) << err.what();
    }
  };
  auto wide = c;
  wide.lstm_size = 16;
  expect_error(wide, "architecture");
  auto missing = c;
  missing.init_policy = (dir.path() / "none").string();
  expect_error(missing, "no such file");

  // A resumed run takes the actor from its checkpoint: the init policy may be gone by then.
  {
    auto first = c;
    first.episodes = 2;
    ToyEnvironment e(toy());
    Rdpg run(first, e);
    run.train({dir.path() / "fine-tune", false, {}, {}});
  }
  std::filesystem::remove_all(dir.path() / "p");
  ToyEnvironment env_r(toy());
  Rdpg resumed(c, env_r);
  EXPECT_NO_THROW(resumed.train({dir.path() / "fine-tune", true, {}, {}}));
  EXPECT_EQ(resumed.counters.episode, 3);
}

TEST(Policy, LoadedPolicyActsLikeTheActor) {
  TempDir dir;
  ToyEnvironment env(toy());
  Rdpg a(small(3), env);
  for (int k = 0; k < 3; ++k) a.train_episode();
  a.save_policy(dir.path() / "p");
  auto loaded = RlPolicy::load(dir.path() / "p");
  EXPECT_EQ(loaded.network().describe(), a.network.describe());
  RlPolicy live(a.actor);
  std::vector<std::uint64_t> seeds{1, 2};
  EXPECT_EQ(evaluate_rms(env, loaded, seeds), evaluate_rms(env, live, seeds));
  // The settled RMS leaves out the first frames of each episode: with none left out it is the whole RMS, and a
  // start-up larger than the steady state makes it smaller.
  const EvaluationRms all = evaluate(env, live, seeds, 0);
  EXPECT_EQ(all.rms, all.rms_settled);
  EXPECT_EQ(all.rms, evaluate_rms(env, live, seeds));
  control::OpenLoop open;
  const EvaluationRms late = evaluate(env, open, seeds, env.episode_length() - 1);  // the last frame only
  EXPECT_GT(late.rms_settled, 0.0);
  EXPECT_NE(late.rms_settled, late.rms);
  // act() runs the LSTM one step at a time and reset() clears its memory.
  Eigen::VectorXd o(2), prev(2), a1(2), a2(2);
  o << 0.1, -0.2;
  prev << 0.05, 0.0;
  loaded.reset();
  loaded.act(o, prev, a1);
  loaded.act(o, prev, a2);
  EXPECT_NE(a1, a2);
  loaded.reset();
  loaded.act(o, prev, a2);
  EXPECT_EQ(a1, a2);
  EXPECT_LE(a1.cwiseAbs().maxCoeff(), env.action_limit());
}

// A residual learner on the toy loop with an integrator as its base (small(), without teacher episodes and
// pre-training), inputs with the command integral and one average.
RdpgConfig residual_config(std::int64_t episodes) {
  RdpgConfig c = small(episodes);
  c.residual = true;
  c.pretrain_steps = 0;
  c.integrator_episodes = 0;
  c.command_integral = true;
  c.input_memory = {5};
  return c;
}

TEST(Residual, TheActorStartsAsItsBaseController) {
  ToyEnvironment inner(toy());
  control::Integrator base(0.5);
  control::ResidualEnvironment env(inner, base);
  Rdpg learner(residual_config(3), env);
  learner.base = &base;
  EXPECT_EQ(learner.network.observation_size, 4);  // o_t and the base's command
  EXPECT_TRUE(learner.actor_learned());            // the base itself is a policy
  control::Integrator alone(0.5);
  EXPECT_EQ(learner.evaluation().rms, evaluate_rms(inner, alone, learner.eval_seeds()));
  // Without exploration every correction is zero, and the base's command is in the observations.
  const Episode e = learner.collect(3, 0.0, false).episode;
  ASSERT_EQ(e.length, 40);
  for (const float a : e.actions) EXPECT_EQ(a, 0.0F);
  double largest = 0.0;
  for (std::int64_t t = 0; t < e.length; ++t) {
    const float* o = e.observations.data() + 4 * t;
    for (int i = 0; i < 2; ++i) {
      EXPECT_FLOAT_EQ(o[2 + i], static_cast<float>(0.5 * units::kRadPerLambdaD * o[i])) << t;
      largest = std::max(largest, std::abs(static_cast<double>(o[2 + i])));
    }
  }
  EXPECT_GT(largest, 1e-3);
}

TEST(Residual, APolicyCarriesItsBaseAndActsAsInTraining) {
  TempDir dir;
  ToyEnvironment inner(toy());
  control::Integrator base(0.5);
  control::ResidualEnvironment env(inner, base);
  const RdpgConfig c = residual_config(4);
  Rdpg learner(c, env);
  learner.base = &base;
  for (int k = 0; k < 4; ++k) learner.train_episode();
  ASSERT_GT(learner.counters.train_steps, c.critic_warmup_steps);  // the actor has moved
  const double trained = learner.evaluation().rms;
  control::Integrator alone(0.5);
  EXPECT_NE(trained, evaluate_rms(inner, alone, learner.eval_seeds()));
  learner.save_policy(dir.path() / "p");
  RlPolicy loaded = RlPolicy::load(dir.path() / "p");
  ASSERT_NE(loaded.base(), nullptr);
  EXPECT_EQ(loaded.base()->name(), "integrator");
  EXPECT_EQ(loaded.observation_size(), 2);
  // On the loop alone it adds the base's command to the correction as the residual environment did in training.
  EXPECT_EQ(evaluate_rms(inner, loaded, learner.eval_seeds()), trained);
  // The real-time runtime runs an actor alone: no export of a residual policy.
  try {
    runtime_model_of_policy(dir.path() / "p");
    ADD_FAILURE() << "exported";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("residual policy"), std::string::npos) << e.what();
  }
  // A learner without its base cannot write a residual policy.
  learner.base = nullptr;
  EXPECT_THROW(learner.save_policy(dir.path() / "q"), Error);
}

TEST(Residual, BehaviourCloningMeasuresTheCorrectionAgainstTheBasesCommands) {
  ToyEnvironment inner(toy());
  control::Integrator base(0.5);
  control::ResidualEnvironment env(inner, base);
  RdpgConfig c = residual_config(5);
  c.bc_weight = 0.5;
  c.bc_target = BcTarget::kInitialActor;
  Rdpg learner(c, env);
  learner.base = &base;
  for (int k = 0; k < 3; ++k) learner.train_episode();
  // The distance E[pi^2] / E[b^2] of the zero correction is 0, then grows as the actor moves, still far below 1 (a
  // correction as large as the base's command); a zero reference alone would give E[pi^2] / 1e-30.
  ASSERT_GT(learner.counters.train_steps, c.critic_warmup_steps);
  const double distance = learner.losses(learner.sample()).bc_distance.item<double>();
  EXPECT_GT(distance, 0.0);
  EXPECT_LT(distance, 0.1);
  EXPECT_GE(learner.log.back().bc_distance, 0.0);
  EXPECT_LT(learner.log.back().bc_distance, 0.1);
}

TEST(Residual, TheConfigurationRefusesTeacherEpisodesPretrainingAndDagger) {
  const auto message = [](RdpgConfig c) {
    try {
      c.validate();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(valid)");
  };
  RdpgConfig c = residual_config(3);
  EXPECT_EQ(message(c), "(valid)");
  c.pretrain_steps = 10;
  EXPECT_NE(message(c).find("set rdpg.pretrain_steps = 0"), std::string::npos) << message(c);
  c = residual_config(3);
  c.integrator_episodes = 2;
  EXPECT_NE(message(c).find("set rdpg.integrator_episodes = 0"), std::string::npos) << message(c);
  c = residual_config(3);
  c.teacher = Teacher::kPredictive;
  c.dagger = true;
  EXPECT_NE(message(c).find("set rdpg.dagger = false"), std::string::npos) << message(c);
  c = residual_config(3);
  c.bc_weight = 0.1;
  EXPECT_NE(message(c).find("initial_actor"), std::string::npos) << message(c);
  c.bc_target = BcTarget::kInitialActor;  // the zero correction is the actor to stay near
  EXPECT_EQ(message(c), "(valid)");
}

}  // namespace
}  // namespace aorl::rl
