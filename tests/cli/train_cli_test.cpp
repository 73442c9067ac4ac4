// aorl train as a user runs it: stopped by SIGTERM (or Ctrl-C) part way, then continued with --resume; the result
// must be the one of an uninterrupted run, episode by episode.

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/command.hpp"
#include "aorl/lab/experiments.hpp"

namespace {

namespace fs = std::filesystem;
using aorl::test_support::run_aorl;

// A small training on the optics tip/tilt loop: 100-frame episodes, a few short training steps each.
std::vector<std::string> train_args(int episodes, const fs::path& out) {
  return {"train", "--scenario", "vibrations", "--set", "loop.episode_length=100", "--set",
          "loop.stroke_limit_rad=4", "--episodes", std::to_string(episodes), "--tune-seconds", "0.2",
          "--rdpg", "warmup_episodes=1", "--rdpg", "train_steps_per_episode=3", "--rdpg", "batch_size=4",
          "--rdpg", "sequence_length=10", "--rdpg", "burn_in=5", "--rdpg", "eval_every=2", "--rdpg",
          "eval_episodes=1", "--rdpg", "critic_warmup_steps=2", "--rdpg", "pretrain_steps=5", "--rdpg",
          "checkpoint_every=1000", "--no-report", "--out", out.string()};
}

std::string joined(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += a + " ";
  return s;
}

std::size_t log_rows(const fs::path& dir) {
  std::ifstream in(dir / "train_log.csv");
  std::size_t n = 0;
  for (std::string line; std::getline(in, line);) n += !line.empty();
  return n > 0 ? n - 1 : 0;
}

// The lines of train_log.csv, each without its last field (wall_s).
std::vector<std::string> log_lines_without_wall_time(const fs::path& dir) {
  std::ifstream in(dir / "train_log.csv");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) lines.push_back(line.substr(0, line.rfind(',')));
  }
  return lines;
}

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

TEST(TrainCli, StoppedBySigtermThenResumedEqualsAnUninterruptedRun) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path root = fs::temp_directory_path() / ("aorl_train_cli_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);

  // Stop a long run once it has logged two episodes.
  const fs::path stopped = root / "stopped";
  aorl::lab::ChildProcess training(AORL_BINARY, train_args(1000, stopped), root / "stopped.log");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (log_rows(stopped) < 2 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_GE(log_rows(stopped), 2u) << "no training progress in 120 s";
  EXPECT_EQ(training.stop(120.0), 128 + SIGTERM);  // SIGTERM, and up to 120 s to finish the episode
  const nlohmann::json s = read_json(stopped / "summary.json");
  EXPECT_FALSE(s.at("completed").get<bool>());
  const int k = s.at("episodes").get<int>();
  EXPECT_GE(k, 2);
  EXPECT_LT(k, 1000);
  EXPECT_EQ(log_rows(stopped), static_cast<std::size_t>(k));
  EXPECT_TRUE(fs::exists(stopped / "checkpoint.pt"));
  EXPECT_TRUE(fs::exists(stopped / "policy" / "policy.pt"));

  // Continue to k + 2 episodes; and the same k + 2 episodes without a stop.
  const auto resumed = run_aorl(joined(train_args(k + 2, stopped)) + "--resume");
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  const fs::path straight = root / "straight";
  const auto r = run_aorl(joined(train_args(k + 2, straight)));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(read_json(stopped / "summary.json").at("completed").get<bool>());

  // Episode by episode, everything but the wall time (the last column) is identical to the last digit (one thread).
  const std::vector<std::string> a = log_lines_without_wall_time(stopped);
  const std::vector<std::string> b = log_lines_without_wall_time(straight);
  ASSERT_EQ(a.size(), static_cast<std::size_t>(k + 3));  // header and k + 2 episodes
  EXPECT_EQ(a, b);
  EXPECT_EQ(read_json(stopped / "summary.json").at("rms_rl"), read_json(straight / "summary.json").at("rms_rl"));
  fs::remove_all(root);
}

// The gain search runs once per run: recorded in DIR/gain_search.json and read back by --resume (on a bench a search is
// minutes of real time and noisy, so a resumed run keeps its reference); a changed search runs again.
TEST(TrainCli, ResumeKeepsTheGainSearchTheRunStartedWith) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_gain_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto first = run_aorl(joined(train_args(2, out)));
  ASSERT_EQ(first.status, 0) << first.output;
  nlohmann::json record = read_json(out / "gain_search.json");
  const double searched = record.at("gain").get<double>();
  EXPECT_EQ(read_json(out / "summary.json").at("integrator_gain").get<double>(), searched);
  EXPECT_GT(record.at("gains").size(), 10u);
  EXPECT_EQ(record.at("gains").size(), record.at("rms_values").size());
  EXPECT_EQ(record.at("inputs").at("seconds_per_gain").get<double>(), 0.2);

  // A recorded gain (changed by hand here, so that reading it shows) is the resumed run's reference.
  record["gain"] = 0.123;
  std::ofstream(out / "gain_search.json") << record.dump();
  const auto resumed = run_aorl(joined(train_args(3, out)) + "--resume");
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("integrator gain 0.123 from"), std::string::npos) << resumed.output;
  EXPECT_EQ(read_json(out / "summary.json").at("integrator_gain").get<double>(), 0.123);
  EXPECT_EQ(read_json(out / "summary.json").at("episodes").get<int>(), 3);

  // Another --tune-seconds is another search: it runs again and is recorded.
  std::vector<std::string> args = train_args(4, out);
  const auto tune = std::find(args.begin(), args.end(), "--tune-seconds");
  ASSERT_NE(tune, args.end());
  *(tune + 1) = "0.3";
  const auto changed = run_aorl(joined(args) + "--resume");
  ASSERT_EQ(changed.status, 0) << changed.output;
  EXPECT_NE(changed.output.find("searching again"), std::string::npos) << changed.output;
  const double again = read_json(out / "summary.json").at("integrator_gain").get<double>();
  EXPECT_NE(again, 0.123);
  EXPECT_EQ(read_json(out / "gain_search.json").at("gain").get<double>(), again);
  EXPECT_EQ(read_json(out / "gain_search.json").at("inputs").at("seconds_per_gain").get<double>(), 0.3);
  fs::remove_all(out);
}

// A resume with another scenario (here another servo lag) evaluates on other episodes: the earlier best policy is put
// aside and the best is chosen again from the resumed episode on; a later resume of the same scenario keeps that.
TEST(TrainCli, ResumeWithAnotherScenarioChoosesTheBestPolicyAgain) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_rescenario_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto first = run_aorl(joined(train_args(2, out)));
  ASSERT_EQ(first.status, 0) << first.output;
  EXPECT_EQ(read_json(out / "summary.json").at("best_eval_iterations").get<int>(), 200);  // the only evaluation
  ASSERT_TRUE(fs::exists(out / "policy_best" / "policy.pt"));

  const std::string lag2 = "--set loop.lag_frames=2 --resume";
  const auto changed = run_aorl(joined(train_args(4, out)) + lag2);
  ASSERT_EQ(changed.status, 0) << changed.output;
  EXPECT_NE(changed.output.find("keys that differ: loop.lag_frames)"), std::string::npos) << changed.output;
  EXPECT_TRUE(fs::exists(out / "policy_best_to_episode_2" / "policy.pt"));
  EXPECT_TRUE(fs::exists(out / "policy_best" / "policy.pt"));
  EXPECT_EQ(read_json(out / "summary.json").at("best_eval_iterations").get<int>(), 400);

  const auto same = run_aorl(joined(train_args(6, out)) + lag2);
  ASSERT_EQ(same.status, 0) << same.output;
  EXPECT_EQ(same.output.find("keys that differ"), std::string::npos) << same.output;
  EXPECT_FALSE(fs::exists(out / "policy_best_to_episode_4"));
  EXPECT_GE(read_json(out / "summary.json").at("best_eval_iterations").get<int>(), 400);

  // An entry of an array of tables is named by its index, as --set names it.
  const auto entry = run_aorl(joined(train_args(7, out)) + lag2 + " --set disturbance.vibration.1.amplitude=0.3");
  ASSERT_EQ(entry.status, 0) << entry.output;
  EXPECT_NE(entry.output.find("keys that differ: disturbance.vibration.1.amplitude)"), std::string::npos)
      << entry.output;
  fs::remove_all(out);
}

TEST(TrainCli, TimeBudgetEndsTrainingWithAPolicy) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_budget_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto r = run_aorl(joined(train_args(100000, out)) + "--time-budget 2");
  ASSERT_EQ(r.status, 0) << r.output;
  const nlohmann::json s = read_json(out / "summary.json");
  EXPECT_FALSE(s.at("completed").get<bool>());
  EXPECT_EQ(s.at("stopped_by"), "time budget");
  EXPECT_GE(s.at("episodes").get<int>(), 1);
  EXPECT_LT(s.at("episodes").get<int>(), 100000);
  EXPECT_EQ(log_rows(out), s.at("episodes").get<std::size_t>());
  EXPECT_TRUE(fs::exists(out / "policy" / "policy.pt"));
  EXPECT_NE(run_aorl(joined(train_args(10, out)) + "--time-budget -1").status, 0);  // not a positive number
  fs::remove_all(out);
}

// eval_every=0 asks for no evaluation episodes during training (a bench's time saved): none is run, no best policy is
// kept, and the final policy is still evaluated for the summary.
TEST(TrainCli, EvalEveryZeroRunsNoEvaluationDuringTraining) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_noeval_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto r = run_aorl(joined(train_args(4, out)) + "--rdpg eval_every=0");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find(", eval "), std::string::npos) << r.output;
  const nlohmann::json s = read_json(out / "summary.json");
  EXPECT_EQ(s.at("best_eval_rms").get<double>(), -1.0);
  EXPECT_EQ(s.at("policy_best"), "");
  EXPECT_FALSE(fs::exists(out / "policy_best"));
  EXPECT_GT(s.at("rms_rl").get<double>(), 0.0);
  EXPECT_EQ(log_rows(out), 4u);
  fs::remove_all(out);
}

// A run that ends inside its warm-up (here 2 episodes of a 3-episode warm-up) has an actor that is still its random
// initialization: it is not evaluated and not written as a policy, and the run says so; the checkpoint resumes.
TEST(TrainCli, ARunEndedInItsWarmUpWritesNoPolicy) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_warmup_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto r = run_aorl(joined(train_args(2, out)) + "--rdpg warmup_episodes=3");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("no policy: the actor has learned nothing yet"), std::string::npos) << r.output;
  const nlohmann::json s = read_json(out / "summary.json");
  EXPECT_TRUE(s.at("rms_rl").is_null());
  EXPECT_EQ(s.at("final_evaluation"), "skipped: the actor has learned nothing yet");
  EXPECT_EQ(s.at("policy"), "");
  EXPECT_FALSE(fs::exists(out / "policy"));
  EXPECT_TRUE(fs::exists(out / "checkpoint.pt"));
  const auto resumed = run_aorl(joined(train_args(4, out)) + "--rdpg warmup_episodes=3 --resume");
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_TRUE(fs::exists(out / "policy" / "policy.pt"));
  EXPECT_GT(read_json(out / "summary.json").at("rms_rl").get<double>(), 0.0);
  fs::remove_all(out);
}

TEST(TrainCli, BehaviourCloningShowsTheDistanceToTheIntegrator) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_bc_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto r = run_aorl(joined(train_args(3, out)) + "--rdpg bc_weight=0.1");
  ASSERT_EQ(r.status, 0) << r.output;
  // The last row's bc_distance (the column before wall_s) is the one the progress line shows.
  const std::vector<std::string> lines = log_lines_without_wall_time(out);
  ASSERT_EQ(lines.size(), 4u);
  const std::string& last = lines.back();
  const double distance = std::stod(last.substr(last.rfind(',') + 1));
  EXPECT_GT(distance, 0.0) << last;
  EXPECT_NE(r.output.find("episode 3/3, 300 frames, "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(fmt::format(", distance to the integrator {:.3f}", distance)), std::string::npos)
      << r.output;
  // Without the term: no such column value, no such words.
  const auto plain = run_aorl(joined(train_args(3, out)));
  ASSERT_EQ(plain.status, 0) << plain.output;
  EXPECT_EQ(plain.output.find("distance to the integrator"), std::string::npos) << plain.output;
  fs::remove_all(out);
}

TEST(TrainCli, APredictiveTeacherCollectsTheFirstEpisodesAndIsPreTrainedOn) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_teacher_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string teacher =
      "--rdpg teacher=predictive --rdpg teacher_history=16 --rdpg teacher_startup=true --rdpg teacher_id_seconds=5 "
      "--rdpg integrator_episodes=";
  const auto r = run_aorl(joined(train_args(3, out)) + teacher + "2");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("teacher: predictive controller (16 frames of past, startup predictors) fitted on 5 s "
                          "(seed 1001)"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("actor pre-trained to the predictive controller in 5 steps"), std::string::npos)
      << r.output;
  // The collector column of train_log.csv (the fourth).
  const std::vector<std::string> lines = log_lines_without_wall_time(out);
  ASSERT_EQ(lines.size(), 4u);
  std::vector<std::string> collectors;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::string rest = lines[i];
    for (int field = 0; field < 3; ++field) rest = rest.substr(rest.find(',') + 1);
    collectors.push_back(rest.substr(0, rest.find(',')));
  }
  EXPECT_EQ(collectors, (std::vector<std::string>{"predictive", "predictive", "policy"}));
  // Pre-training on the teacher's episodes needs them over the whole warm-up (warmup_episodes=1 here).
  const auto none = run_aorl(joined(train_args(3, out)) + teacher + "0");
  EXPECT_NE(none.status, 0);
  EXPECT_NE(none.output.find("rdpg.integrator_episodes (0) must be >= rdpg.warmup_episodes (1)"), std::string::npos)
      << none.output;
  fs::remove_all(out);
}

// DAgger with the long-memory inputs, end to end: the teacher collects the first episode, the policy the others
// with the teacher's labels and supervised steps in place of RL steps; the policy exports as runtime format 4.
TEST(TrainCli, DaggerWithTheInputMemoryTrainsAndExports) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_dagger_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto r = run_aorl(joined(train_args(3, out)) +
                          "--rdpg teacher=predictive --rdpg teacher_history=16 --rdpg teacher_id_seconds=5 "
                          "--rdpg integrator_episodes=1 --rdpg dagger=true --rdpg 'input_memory=[10,100]' "
                          "--rdpg command_integral=true");
  ASSERT_EQ(r.status, 0) << r.output;
  // The progress lines say whose episode it was and the round's supervised MSE.
  EXPECT_NE(r.output.find("episode 1/3, 100 frames"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("lambda/D (teacher: predictive), DAgger MSE "), std::string::npos) << r.output;
  const std::vector<std::string> lines = log_lines_without_wall_time(out);
  ASSERT_EQ(lines.size(), 4u);
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> fields;
    std::stringstream row(lines[i]);
    for (std::string f; std::getline(row, f, ',');) fields.push_back(f);
    ASSERT_GT(fields.size(), 11u) << lines[i];
    EXPECT_EQ(fields[3], i == 1 ? "predictive" : "policy") << lines[i];
    EXPECT_EQ(fields[2], "0") << "no RL steps: " << lines[i];
    EXPECT_GT(std::stod(fields[10]), 0.0) << "the supervised MSE: " << lines[i];
  }
  const auto exported = run_aorl("export --policy " + (out / "policy").string());
  ASSERT_EQ(exported.status, 0) << exported.output;
  EXPECT_NE(exported.output.find("format version 4"), std::string::npos) << exported.output;
  EXPECT_NE(exported.output.find("integral=1 memory=10,100"), std::string::npos) << exported.output;
  fs::remove_all(out);
}

// Residual control end to end: the actor learns a correction of the predictive controller, the policy carries that
// controller to aorl evaluate, and the real-time export refuses it.
TEST(TrainCli, AResidualPolicyCorrectsItsBaseControllerAndEvaluatesWithIt) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_residual_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string residual =
      "--rdpg residual=true --rdpg teacher=predictive --rdpg teacher_history=16 --rdpg teacher_id_seconds=5 ";
  // The stabilised preset's integrator pre-training has no place in a residual run: a clear error first.
  const auto refused = run_aorl(joined(train_args(3, out)) + residual);
  EXPECT_NE(refused.status, 0);
  EXPECT_NE(refused.output.find("rdpg.residual = true starts the actor as the base controller (the teacher) and "
                                "corrects it: set rdpg.integrator_episodes = 0, rdpg.pretrain_steps = 0"),
            std::string::npos)
      << refused.output;
  const auto r = run_aorl(joined(train_args(3, out)) + residual +
                          "--rdpg pretrain_steps=0 --rdpg integrator_episodes=0 --rdpg bc_weight=0.5 "
                          "--rdpg bc_target=initial_actor");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("residual: the actor corrects the predictive controller"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(", distance to the zero correction "), std::string::npos) << r.output;
  const nlohmann::json summary = read_json(out / "summary.json");
  EXPECT_EQ(summary.at("residual_base"), "predictive");
  EXPECT_GT(summary.at("train_steps").get<int>(), 0);
  const fs::path eval = out.string() + "_eval";
  const auto evaluated = run_aorl("evaluate --scenario vibrations --policy " + (out / "policy").string() +
                                  " --seconds 0.3 --tune-seconds 0.2 --no-report --out " + eval.string());
  ASSERT_EQ(evaluated.status, 0) << evaluated.output;
  EXPECT_GT(read_json(eval / "summary.json").at("rms_rl").get<double>(), 0.0);
  EXPECT_EQ(read_json(eval / "summary.json").at("residual_base"), "predictive");
  EXPECT_NE(evaluated.output.find("(a residual policy: the actor corrects the predictive controller it carries)"),
            std::string::npos)
      << evaluated.output;
  // Fine-tuned by the evolution strategy, the policy keeps its base.
  const fs::path tuned = out.string() + "_es";
  const auto es = run_aorl("es-tune --scenario vibrations --set loop.episode_length=100 --policy " +
                           (out / "policy").string() + " --iterations 2 --pairs 2 --eval-every 1 --out " +
                           tuned.string());
  ASSERT_EQ(es.status, 0) << es.output;
  EXPECT_NE(es.output.find("iteration 2/2"), std::string::npos) << es.output;
  const nlohmann::json es_summary = read_json(tuned / "summary.json");
  EXPECT_EQ(es_summary.at("iterations"), 2);
  EXPECT_LE(es_summary.at("validation_rms_best").get<double>(), es_summary.at("validation_rms_start").get<double>());
  const auto tuned_eval = run_aorl("evaluate --scenario vibrations --policy " + (tuned / "policy").string() +
                                   " --seconds 0.3 --tune-seconds 0.2 --no-report --out " + eval.string());
  ASSERT_EQ(tuned_eval.status, 0) << tuned_eval.output;
  EXPECT_EQ(read_json(eval / "summary.json").at("residual_base"), "predictive");
  fs::remove_all(tuned);

  const auto exported = run_aorl("export --policy " + (out / "policy").string());
  EXPECT_NE(exported.status, 0);
  EXPECT_NE(exported.output.find("a residual policy (the actor corrects a predictive controller)"), std::string::npos)
      << exported.output;
  const auto checked = run_aorl("critic-check --run " + out.string());
  EXPECT_NE(checked.status, 0);
  EXPECT_NE(checked.output.find("a residual run (rdpg.residual = true)"), std::string::npos) << checked.output;
  fs::remove_all(out);
  fs::remove_all(eval);
}

TEST(TrainCli, CriticCheckOfATrainingRun) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_critic_" + std::to_string(::getpid()));
  fs::remove_all(out);
  ASSERT_EQ(run_aorl(joined(train_args(2, out))).status, 0);
  const auto r = run_aorl("critic-check --run " + out.string() + " --frames 2 --first-frame 10");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("1 episodes x 2 frames x 2 axes"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("cosine "), std::string::npos) << r.output;
  // gamma 0.99 would need 688 frames of return: the horizon is half of the 100-frame episodes.
  const nlohmann::json check = read_json(out / "critic_check.json");
  EXPECT_EQ(check["horizon_frames"], 50);
  ASSERT_EQ(check["samples"].size(), 4u);
  EXPECT_EQ(check["samples"][0]["frame"], 10);
  EXPECT_EQ(check["samples"][2]["frame"], 50);
  EXPECT_EQ(check["iterations"], 200);
  // A folder without a checkpoint is named in the error.
  const auto missing = run_aorl("critic-check --run " + (out / "absent").string());
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.output.find((out / "absent" / "checkpoint.pt").string()), std::string::npos) << missing.output;
  fs::remove_all(out);
}

// The default learner as a new user runs it: `aorl train` with no learner flags trains the linear hindsight policy,
// writes runtime policies that evaluate, export and latency take from the run's folder, and reports both the final
// and the kept policy beside the integrator on the same evaluation episodes.
TEST(TrainCli, TheDefaultLearnerWritesARuntimePolicyThatEvaluateAndExportRun) {
  if (run_aorl("--help").output.find("train") == std::string::npos) GTEST_SKIP() << "built without `aorl train`";
  const fs::path out = fs::temp_directory_path() / ("aorl_train_ls_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const auto r = run_aorl("train --scenario vibrations --ls episodes=4 --ls warmup_episodes=2 --ls episode_frames=2000"
                          " --ls validate_every=1 --tune-seconds 0.5 --no-report --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("hindsight-ls: 4 episodes of 2000 frames"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(out / "policy" / "policy.aorlrt"));
  EXPECT_TRUE(fs::exists(out / "policy_best" / "policy.aorlrt"));
  EXPECT_FALSE(fs::exists(out / "policy" / "policy.pt"));
  EXPECT_EQ(log_rows(out), 4u);
  const nlohmann::json summary = read_json(out / "summary.json");
  EXPECT_EQ(summary.at("learner"), "hindsight-ls");
  EXPECT_EQ(summary.at("episode_frames"), 2000);
  // Two fitted rounds on the vibrations preset are already well below the optimal integrator.
  EXPECT_GT(summary.at("ratio").get<double>(), 3.0) << summary.dump();
  EXPECT_GT(summary.at("ratio_kept").get<double>(), 3.0) << summary.dump();
  EXPECT_DOUBLE_EQ(summary.at("rms_integrator").get<double>() / summary.at("rms_rl").get<double>(),
                   summary.at("ratio").get<double>());
  const std::string resolved = [&] {
    std::ifstream in(out / "hindsight_ls.toml");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }();
  EXPECT_NE(resolved.find("episodes = 4"), std::string::npos) << resolved;

  // evaluate takes the run's folder (its policy/), in the runtime it was trained in.
  const fs::path eval = out / "eval";
  const auto e = run_aorl("evaluate --scenario vibrations --policy " + out.string() +
                          " --seconds 1 --no-report --out " + eval.string());
  ASSERT_EQ(e.status, 0) << e.output;
  const nlohmann::json evaluated = read_json(eval / "summary.json");
  EXPECT_EQ(evaluated.at("runtime"), "rt");
  EXPECT_GT(evaluated.at("ratio").get<double>(), 3.0) << evaluated.dump();
  const auto x = run_aorl("export --policy " + out.string());
  ASSERT_EQ(x.status, 0) << x.output;
  EXPECT_NE(x.output.find("format version 7"), std::string::npos) << x.output;
  EXPECT_NE(x.output.find("linear=1"), std::string::npos) << x.output;
  const auto l = run_aorl("latency --scenario vibrations --policy " + out.string() + " --steps 2000 --warmup 100");
  ASSERT_EQ(l.status, 0) << l.output;
  EXPECT_NE(l.output.find("is a linear runtime policy"), std::string::npos) << l.output;

  // RDPG's options need its learner; a hindsight-ls key that does not exist is named.
  const auto mixed = run_aorl("train --scenario vibrations --learner hindsight-ls --rdpg episodes=2 --out " +
                              (out / "mixed").string());
  EXPECT_NE(mixed.status, 0);
  EXPECT_NE(mixed.output.find("add --learner rdpg"), std::string::npos) << mixed.output;
  const auto unknown = run_aorl("train --scenario vibrations --ls gamma=0.9 --out " + (out / "unknown").string());
  EXPECT_NE(unknown.status, 0);
  EXPECT_NE(unknown.output.find("unknown hindsight_ls key 'gamma'"), std::string::npos) << unknown.output;
  fs::remove_all(out);
}

}  // namespace
