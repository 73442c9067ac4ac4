// The hindsight least-squares learner: its keys, that it learns (a vibration and a power law, against the optimal
// integrator), that a rerun with one seed is bit-identical, and that its policy is the runtime's linear model.

#include "aorl/rl/hindsight_ls.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "aorl/config/scenario.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "aorl/rt/controller.hpp"
#include "aorl/rt/features.hpp"
#include "aorl/rt/policy.hpp"

namespace aorl::rl {
namespace {

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(HindsightLsConfig, KeysHaveRangesAndErrorsNameKeyAndValue) {
  HindsightLsConfig c;
  EXPECT_NO_THROW(c.validate());
  set_hindsight_ls_key(c, "episodes", "7");
  EXPECT_EQ(c.episodes, 7);
  set_hindsight_ls_key(c, "input_segments", "[100, 300]");
  EXPECT_EQ(c.input_segments, (std::vector<std::int64_t>{100, 300}));
  EXPECT_NE(message_of([&] { set_hindsight_ls_key(c, "episodes", "0"); }).find("hindsight_ls.episodes = 0"),
            std::string::npos);
  EXPECT_NE(message_of([&] { set_hindsight_ls_key(c, "exploration", "nan"); }).find("hindsight_ls.exploration"),
            std::string::npos);
  EXPECT_NE(message_of([&] { set_hindsight_ls_key(c, "episodes", "2.5"); }).find("expected an integer"),
            std::string::npos);
  const std::string unknown = message_of([&] { set_hindsight_ls_key(c, "gamma", "0.9"); });
  EXPECT_NE(unknown.find("unknown hindsight_ls key 'gamma'"), std::string::npos);
  EXPECT_NE(unknown.find("replay_episodes"), std::string::npos);  // the keys are listed
  EXPECT_NE(message_of([&] { set_hindsight_ls_key(c, "input_segments", "[300, 100]"); }).find("ascending"),
            std::string::npos);
  // Every key is documented, and to_toml() reads back to the same configuration.
  EXPECT_NE(describe_hindsight_ls_keys().find("hindsight_ls.ridge = 1e-09  # Ridge"), std::string::npos);
  // The guide lists every key as the table describes it.
  std::ifstream guide(std::string(AORL_SOURCE_DIR) + "/docs/hindsight-ls.md");
  std::stringstream text;
  text << guide.rdbuf();
  EXPECT_NE(text.str().find(describe_hindsight_ls_keys()), std::string::npos)
      << "docs/hindsight-ls.md's key list differs from describe_hindsight_ls_keys():\n"
      << describe_hindsight_ls_keys();
  HindsightLsConfig d;
  d.episodes = 3;
  d.input_memory = {5, 50};
  d.ridge = 1e-6;
  HindsightLsConfig e;
  apply_hindsight_ls_table(e, d.to_toml(), "test", {});
  EXPECT_EQ(e.to_toml(), d.to_toml());
  EXPECT_EQ(hindsight_ls_keys().size(), 15u);
}

// One axis-pair loop with the linear sensor: `disturbance` TOML lines under [disturbance...].
config::Scenario scenario(const std::string& disturbance, int lag, int episode_length) {
  const std::string toml = "name = 'test'\n[loop]\nlag_frames = " + std::to_string(lag) +
                           "\nepisode_length = " + std::to_string(episode_length) +
                           "\nstroke_limit_rad = 20\n[sensor]\nmodel = 'linear'\n" + disturbance;
  return config::parse_scenario(toml, "test", ".");
}

struct TrainedRun {
  double learned = 0.0, integrator = 0.0;
  std::vector<std::uint8_t> policy;
};

TrainedRun train(const config::Scenario& s, HindsightLsConfig c) {
  loop::TipTiltEnvironment env(s);
  const control::GainSearch search = control::tune_integrator(s, 2.0, 7);
  LoopFacts facts{s.loop.lag_frames, s.loop.lag_jitter_frames, search.gain, search.rms};
  HindsightLs learner(c, env, facts);
  EXPECT_TRUE(learner.train());
  EXPECT_TRUE(learner.fitted());
  control::Integrator integrator(search.gain);
  const auto seeds = learner.evaluation_seeds(2);
  TrainedRun r;
  r.learned = learner.evaluate(learner.policy(), seeds).rms;
  r.integrator = rl::evaluate(env, integrator, seeds, 0).rms;
  r.policy = rt::encode(learner.policy());
  return r;
}

HindsightLsConfig small_config() {
  HindsightLsConfig c;
  c.episodes = 6;
  c.warmup_episodes = 2;
  c.episode_frames = 0;  // the scenario's
  c.input_memory = {10, 30, 100};
  c.input_segments = {300};
  c.validate_every = 2;
  return c;
}

// Two vibrations at lag 3: a linear predictor of a sum of sinusoids from its past is exact, so the learned policy
// leaves far less than the integrator, whose rejection at 40 and 90 Hz is poor.
TEST(HindsightLs, LearnsVibrationsFarBelowTheIntegrator) {
  const auto s = scenario(
      "[[disturbance.vibration]]\nfrequency_hz = 40\namplitude = 0.5\n[[disturbance.vibration]]\nfrequency_hz = 90\n"
      "amplitude = 0.25\naxis = 'y'\n",
      3, 3000);
  const TrainedRun r = train(s, small_config());
  EXPECT_GT(r.integrator / r.learned, 8.0) << "learned " << r.learned << ", integrator " << r.integrator;
}

// A -8/3 power law at lag 3 (no noise): the best controller from the infinite past is about 30 % below the optimal
// integrator (../shared/NOTES.md); a short training reaches most of it.
TEST(HindsightLs, LearnsAPowerLawBelowTheIntegrator) {
  const auto s = scenario("[disturbance.power_law]\nrms = 1.0\n", 3, 5000);
  const TrainedRun r = train(s, small_config());
  EXPECT_GT(r.integrator / r.learned, 1.2) << "learned " << r.learned << ", integrator " << r.integrator;
}

TEST(HindsightLs, OneSeedGivesTheSamePolicyBitForBit) {
  const auto s = scenario("[[disturbance.vibration]]\nfrequency_hz = 40\namplitude = 0.5\n", 2, 1000);
  auto c = small_config();
  c.episodes = 4;
  const TrainedRun a = train(s, c), b = train(s, c);
  EXPECT_EQ(a.policy, b.policy);
  c.seed = 2;
  EXPECT_NE(train(s, c).policy, a.policy);
}

// The policy is the runtime's linear model: a_t = L tanh(S x_t) with x_t the rows of rt::InputRows, through the file
// format and back, and through rt::Policy step by step.
TEST(HindsightLs, PolicyIsTheRuntimesLinearModel) {
  const auto s = scenario("[[disturbance.vibration]]\nfrequency_hz = 40\namplitude = 0.5\n", 3, 1000);
  loop::TipTiltEnvironment env(s);
  auto c = small_config();
  c.episodes = 3;
  HindsightLs learner(c, env, LoopFacts{3, 0, 0.4, 0.2});
  ASSERT_TRUE(learner.train());
  const rt::Model& m = learner.policy();
  EXPECT_TRUE(m.linear());
  EXPECT_EQ(rt::format_version(m), 7u);
  EXPECT_EQ(m.input_size(), static_cast<std::uint32_t>(learner.features().input_size()));
  const rt::Model back = rt::decode(rt::encode(m));
  EXPECT_EQ(rt::encode(back), rt::encode(m));
  EXPECT_EQ(back.pseudo_open_loop, 3u);
  EXPECT_EQ(back.input_segments, (std::vector<std::uint32_t>{300}));

  rt::Policy policy(back);
  rt::InputRows rows(learner.features());
  const auto I = learner.features().input_size();
  std::vector<float> x(static_cast<std::size_t>(I));
  Eigen::VectorXd o = env.reset(5), previous = Eigen::VectorXd::Zero(2);
  double largest = 0.0;
  for (int t = 0; t < 800; ++t) {
    float of[2] = {static_cast<float>(o[0]), static_cast<float>(o[1])};
    float pf[2] = {static_cast<float>(previous[0]), static_cast<float>(previous[1])};
    float a[2];
    ASSERT_EQ(policy.step(of, pf, a), rt::Status::kOk);
    rows.write(o, x.data());
    Eigen::VectorXd action(2);
    for (int j = 0; j < 2; ++j) {
      double z = 0.0;
      for (std::int64_t k = 0; k < I; ++k) z += double{m.skip_weight[static_cast<std::size_t>(j * I + k)]} * x[k];
      action[j] = m.output_scale[j] * std::tanh(z);
      largest = std::max(largest, std::abs(action[j]));
      EXPECT_NEAR(a[j], action[j], 1e-5 * (1.0 + std::abs(action[j]))) << "frame " << t;
    }
    const auto& step = env.step(action);
    previous = step.applied;
    rows.push(previous);
    o = step.observation;
  }
  EXPECT_GT(largest, 0.01);  // the policy commands something
  // A non-finite observation is a fallback that leaves the policy's memory as it was.
  const float nan[2] = {std::nanf(""), 0.0F}, zero[2] = {0.0F, 0.0F};
  float out[2];
  EXPECT_EQ(policy.step(nan, zero, out), rt::Status::kNonFiniteInput);
}

TEST(HindsightLs, RefusesALoopItCannotLearnOn) {
  const auto s = scenario("[[disturbance.vibration]]\nfrequency_hz = 40\namplitude = 0.5\n", 3, 1000);
  loop::TipTiltEnvironment env(s);
  EXPECT_NE(message_of([&] {
              HindsightLs l(small_config(), env, LoopFacts{3, 0, 0.4, 0.0});
            }).find("integrator's residual RMS must be finite and > 0"),
            std::string::npos);
  auto c = small_config();
  c.episodes = 3;
  c.input_memory = {};
  c.input_segments = {};
  c.observation_history = 600;  // 1206 inputs: one episode of 1000 frames does not fit them
  c.warmup_episodes = 1;
  HindsightLs l(c, env, LoopFacts{3, 0, 0.4, 0.2});
  EXPECT_NE(message_of([&] { l.train(); }).find("frames in the replay for"), std::string::npos);
}

}  // namespace
}  // namespace aorl::rl
