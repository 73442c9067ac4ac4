// aorl train: train an RDPG controller on a scenario, with checkpoints, a training log and the final policy.

#ifdef AORL_RL_COMMANDS

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "aorl/control/integrator.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/control/residual_env.hpp"
#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_env.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg.hpp"
#include "commands.hpp"
#include "common.hpp"
#include "seed_check.hpp"
#include "train_ls.hpp"

namespace aorl::cli {

namespace {

// A milestone of summary.json (the first evaluation below a target, rl::first_evaluated_below):
// {iterations, episode, wall_s} of `row`, or nulls when there is none.
nlohmann::json milestone(const rl::EpisodeLog* row) {
  if (row == nullptr) return {{"iterations", nullptr}, {"episode", nullptr}, {"wall_s", nullptr}};
  return {{"iterations", row->iterations}, {"episode", row->episode}, {"wall_s", row->wall_s}};
}

// The keys of the scenario `now` whose values are not those of the scenario recorded in `recorded` (a run's
// DIR/scenario.toml), as "table.key" from the resolved TOML of both; {"(unreadable)"} when the record cannot be loaded.
std::vector<std::string> changed_scenario_keys(const std::filesystem::path& recorded, const config::Scenario& now) {
  std::string before;
  try {
    before = config::to_toml(config::load_scenario(recorded.string()));
  } catch (const Error&) {
    return {"(unreadable)"};
  }
  const std::string after = config::to_toml(now);
  if (before == after) return {};
  // Each "key = value" line prefixed by its table ("[loop]"; an array entry "[[disturbance.vibration]]" by its index
  // too, as --set names it: "disturbance.vibration.1."), sorted: the lines found on one side only (counted, so that an
  // added copy of an array entry shows too) name the keys.
  const auto keyed_lines = [](const std::string& toml_text) {
    std::vector<std::string> lines;
    std::map<std::string, int> entries;  // array of tables -> entries so far
    std::string table;
    std::istringstream in(toml_text);
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      if (line.front() == '[') {
        table = line.substr(line.find_first_not_of('['));
        table = table.substr(0, table.find(']')) + ".";
        if (line.rfind("[[", 0) == 0) table += std::to_string(entries[table]++) + ".";
        continue;
      }
      lines.push_back(table + line);
    }
    std::sort(lines.begin(), lines.end());
    return lines;
  };
  const std::vector<std::string> a = keyed_lines(before), b = keyed_lines(after);
  std::vector<std::string> differing;
  std::set_symmetric_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(differing));
  std::vector<std::string> keys;
  for (const auto& line : differing) {
    const std::string key = line.substr(0, line.find(" ="));
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) keys.push_back(key);
  }
  // Only tables without keys (e.g. an added empty array entry) differ.
  if (keys.empty()) keys.push_back("(a table or array entry without keys)");
  return keys;
}

// Where a run collected: the bench prefix recorded with its gain search (DIR/gain_search.json, "" = the simulator);
// nullopt when there is no readable record.
std::optional<std::string> recorded_bench(const std::filesystem::path& record) {
  std::ifstream in(record);
  if (!in) return std::nullopt;
  try {
    return nlohmann::json::parse(in).at("inputs").at("bench").get<std::string>();
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

std::string environment_name(const std::string& bench_prefix) {
  return bench_prefix.empty() ? "the simulator" : "the bench " + bench_prefix;
}

// The options of `aorl train`.
struct TrainCommand {
  ScenarioOptions scenario;
  std::string learner;
  std::vector<std::string> ls;
  std::string preset = "stabilised";
  std::vector<std::string> rdpg;
  std::int64_t episodes = -1;
  double time_budget = 0.0;
  std::string seed;  // empty: the learner's configured seed
  double tune_seconds = 0.0;  // 0: tune_seconds_for()
  bool resume = false;
  std::string bench;
  bool no_report = false;
  bool overwrite = false;
  std::string out;
};

// The paper's RDPG (--learner rdpg): configuration, teacher, training, evaluation of the final and best policies,
// summary.json and the report.
void train_rdpg(const TrainCommand& o, std::chrono::steady_clock::time_point started) {
  if (!o.ls.empty()) fail("--ls sets hindsight-ls keys: leave it out with --learner rdpg");
  const config::Scenario scenario = o.scenario.load();

  // The configuration: preset, then the scenario's [rdpg] table, then --rdpg, then the shortcuts.
  rl::RdpgConfig config = rl::RdpgConfig::preset(o.preset);
  const auto keys = rl::apply_rdpg_table(config, scenario.extra_toml, scenario.name, o.rdpg);
  if (o.episodes >= 0) rl::set_rdpg_key(config, "episodes", std::to_string(o.episodes));
  if (!o.seed.empty()) rl::set_rdpg_key(config, "seed", o.seed);
  // The paper preset has no evaluation episodes; train's curve needs them unless eval_every=0 is asked for.
  const auto given = [&keys](const char* key) { return std::find(keys.begin(), keys.end(), key) != keys.end(); };
  if (config.eval_every == 0 && !given("eval_every")) config.eval_every = 5;
  const bool gain_given = given("integrator_gain");

  rl::TrainOptions train;
  train.output_dir = o.out;
  train.resume = o.resume;
  // A resumed run of another scenario than DIR/scenario.toml (another preset, file or --set) evaluates on other
  // episodes: its best policy is chosen again from the resumed episode on (the earlier one is kept aside).
  // So does a switch between the simulator and a bench (or another bench) with the same scenario.
  if (train.resumes()) {
    const std::filesystem::path recorded_scenario = train.output_dir / "scenario.toml";
    if (std::filesystem::exists(recorded_scenario)) {
      const std::vector<std::string> changes = changed_scenario_keys(recorded_scenario, scenario);
      if (!changes.empty()) {
        train.environment_changed = true;
        std::printf("resuming with another scenario than the checkpoint's (keys that differ: %s): the best policy "
                    "is chosen again from here on\n",
                    fmt::format("{}", fmt::join(changes, ", ")).c_str());
      }
    }
    const std::optional<std::string> before = recorded_bench(train.output_dir / kGainSearchFile);
    if (before && *before != o.bench) {
      train.environment_changed = true;
      std::printf("resuming on another environment than the checkpoint's (%s before, %s now): the best policy is "
                  "chosen again from here on\n",
                  environment_name(*before).c_str(), environment_name(o.bench).c_str());
    }
  }
  const std::filesystem::path dir = prepare_output(o.out, scenario);

  // The simulator, or a bench through its streams: every episode's telemetry is then kept in DIR/bench_telemetry,
  // and a stalled bench pauses training inside env.step() until its frames come again (docs/lab.md).
  const RunEnvironment environment = open_environment(scenario, o.bench, dir);
  if (environment.bench) {
    environment.bench->on_stall([](const lab::BenchFaults& f) {
      std::fprintf(stderr, "bench: no frame (timeout %lld); training paused, corrector held\n",
                   static_cast<long long>(f.timeouts));
    });
  }
  loop::Environment& env = *environment.env;

  const std::filesystem::path gain_record = dir / kGainSearchFile;
  const control::GainSearch search =
      recorded_gain_search(environment, scenario, o.tune_seconds, config.seed, gain_record,
                           train.resumes() ? gain_record : std::filesystem::path{});
  if (!gain_given) config.integrator_gain = search.gain;
  std::unique_ptr<control::Controller> teacher;
  if (config.teacher == rl::Teacher::kPredictive) {
    // Fitted as `aorl simulate --controller predictive` fits it: on the simulated scenario, another seed.
    if (environment.bench) {
      fail("rdpg.teacher = \"predictive\" is fitted on the simulated scenario, not on a bench: leave it out with "
           "--bench");
    }
    const std::uint64_t id_seed = id_seed_for(config.seed);
    const control::PredictorOptions predictor_options =
        cli::predictor_options(static_cast<int>(config.teacher_history), config.teacher_startup,
                               {config.teacher_averages.begin(), config.teacher_averages.end()});
    const double id_seconds = id_seconds_for(scenario, config.teacher_id_seconds, memory_frames(predictor_options));
    progress_line("teacher: identification run...");
    teacher = std::make_unique<control::PredictiveController>(
        control::fit_predictive(scenario, id_seconds, id_seed, predictor_options));
    progress_done();
    const std::string averages =
        config.teacher_averages.empty()
            ? std::string()
            : fmt::format(", averages over {} frames", fmt::join(config.teacher_averages, "/"));
    std::printf("teacher: predictive controller (%lld frames of past%s%s) fitted on %.0f s (seed %llu)\n",
                static_cast<long long>(config.teacher_history), averages.c_str(),
                config.teacher_startup ? ", startup predictors" : "", id_seconds,
                static_cast<unsigned long long>(id_seed));
  }
  // Residual control: the learner's environment is the loop with the teacher (or the integrator) in it, and the
  // actor learns the correction to add to its command.
  std::unique_ptr<control::Controller> base;
  std::optional<control::ResidualEnvironment> residual_env;
  if (config.residual) {
    base = teacher ? std::move(teacher) : std::make_unique<control::Integrator>(config.integrator_gain);
    residual_env.emplace(env, *base);
    const std::string whom = config.teacher == rl::Teacher::kPredictive
                                 ? std::string("the predictive controller")
                                 : fmt::format("the integrator (g={:.3f})", config.integrator_gain);
    std::printf("residual: the actor corrects %s; it starts at a zero correction\n", whom.c_str());
  }
  rl::Rdpg learner(config, residual_env ? static_cast<loop::Environment&>(*residual_env) : env);
  learner.teacher = std::move(teacher);
  learner.base = base.get();
  // A bad init_policy fails here, before the baseline episodes; a resumed run takes the actor from its checkpoint.
  if (!config.init_policy.empty() && !train.resumes()) learner.start_from_policy(config.init_policy);
  control::Integrator integrator(search.gain);
  const rl::EvaluationRms reference = rl::evaluate(env, integrator, learner.eval_seeds(),
                                                   static_cast<std::size_t>(config.eval_settle_frames));
  const double baseline = reference.rms, settled_baseline = reference.rms_settled;
  std::printf("integrator (g=%.3f) on the %lld evaluation episodes: RMS %.4f lambda/D (%.4f after %lld frames)\n",
              search.gain, static_cast<long long>(config.eval_episodes), baseline, settled_baseline,
              static_cast<long long>(config.eval_settle_frames));

  train.on_episode = [&](const rl::EpisodeLog& row) {
    // (No settled figure where the episodes are no longer than the settling frames.)
    const std::string settled =
        row.eval_settled_rms_lambda_d > 0.0
            ? fmt::format(", settled {:.4f} ({:.2f}x)", row.eval_settled_rms_lambda_d,
                          settled_baseline / row.eval_settled_rms_lambda_d)
            : std::string{};
    const std::string eval = row.eval_rms_lambda_d >= 0.0
                                 ? fmt::format(", eval {:.4f} ({:.2f}x the integrator){}", row.eval_rms_lambda_d,
                                               baseline / row.eval_rms_lambda_d, settled)
                                 : std::string{};
    const std::string supervised =
        row.supervised_frames > 0 ? fmt::format(" ({} frames by the integrator)", row.supervised_frames) : "";
    // Whose episode it was (the teacher's, before the policy collects) and, with dagger, the round's fit.
    const std::string collector = row.collector != "policy" ? fmt::format(" (teacher: {})", row.collector) : "";
    const std::string dagger =
        config.dagger && row.actor_loss > 0.0 ? fmt::format(", DAgger MSE {:.3g} rad^2", row.actor_loss) : "";
    // bc_weight's term: how far the actor is from its target, the integrator or the initial actor (relative mean
    // square, train_log's bc_distance); a residual actor's initial actor is the zero correction.
    const char* target = config.bc_target == rl::BcTarget::kIntegrator ? "integrator"
                         : config.residual                             ? "zero correction"
                                                                       : "initial actor";
    const std::string cloning =
        row.bc_distance >= 0.0 ? fmt::format(", distance to the {} {:.3f}", target, row.bc_distance) : "";
    std::printf("episode %lld/%lld, %lld frames, %.0f s: rms %.4f lambda/D%s%s%s%s%s\n",
                static_cast<long long>(row.episode + 1), static_cast<long long>(config.episodes),
                static_cast<long long>(row.iterations), row.wall_s, row.rms_lambda_d, collector.c_str(),
                supervised.c_str(), cloning.c_str(), dagger.c_str(), eval.c_str());
    std::fflush(stdout);
  };
  const double budget = o.time_budget;
  const auto over_budget = [started, budget] {
    return budget > 0.0 &&
           std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() >= budget;
  };
  train.stop_requested = [over_budget] { return StopSignals::requested() || over_budget(); };
  // A stop asked for while the bench is stalled ends the wait (the episode is cut there) instead of waiting on.
  if (environment.bench) environment.bench->stop_waiting_if(train.stop_requested);
  bool completed = false;
  {
    const StopSignals signals(kStopMessage);
    completed = learner.train(train);
  }

  // Summary: the final policy beside the integrator on the same evaluation episodes, and the milestones. A stop that
  // ended the wait for a stalled bench leaves no bench to evaluate on: the evaluation is skipped, not run on silence;
  // so is that of an actor stopped before it learned anything (its random initialization; no policy is written).
  const bool bench_lost = environment.bench && environment.bench->faults().interrupted > 0;
  const bool untrained = !learner.actor_learned();
  const bool skipped = bench_lost || untrained;
  const rl::EvaluationRms final_eval = skipped ? rl::EvaluationRms{} : learner.evaluation();
  const double final_rms = final_eval.rms;
  const auto or_null = [skipped](double value) { return skipped ? nlohmann::json() : nlohmann::json(value); };
  const rl::EpisodeLog* best_row = rl::best_evaluated(learner.log, learner.counters.best_since_episode);
  const double best = best_row != nullptr ? best_row->eval_rms_lambda_d : -1.0;
  const std::int64_t best_iterations = best_row != nullptr ? best_row->iterations : 0;
  // Milestones among the evaluations against this scenario's integrator (from the last change of scenario on).
  const auto first_below = [&](double target, bool settled) {
    return milestone(rl::first_evaluated_below(learner.log, target, settled, learner.counters.best_since_episode));
  };
  const double ms_per_step = learner.counters.train_steps > 0
                                 ? 1e3 * learner.counters.wall_s / static_cast<double>(learner.counters.train_steps)
                                 : 0.0;
  nlohmann::json summary{
      {"rms_rl", or_null(final_rms)},
      {"rms_integrator", baseline},
      {"integrator_gain", search.gain},
      {"ratio", or_null(baseline / final_rms)},
      {"best_eval_rms", best},
      {"best_eval_iterations", best_iterations},
      {"beats_integrator", first_below(baseline, false)},
      {"reaches_6x", first_below(baseline / 6.0, false)},
      {"reaches_10x", first_below(baseline / 10.0, false)},
      {"rms_rl_settled", or_null(final_eval.rms_settled)},
      {"rms_integrator_settled", settled_baseline},
      {"ratio_settled", or_null(settled_baseline / final_eval.rms_settled)},
      {"settle_frames", config.eval_settle_frames},
      {"reaches_6x_settled", first_below(settled_baseline / 6.0, true)},
      {"reaches_10x_settled", first_below(settled_baseline / 10.0, true)},
      {"completed", completed},
      {"stopped_by", completed ? "" : (StopSignals::requested() ? "signal" : "time budget")},
      {"episodes", learner.counters.episode},
      {"iterations", learner.counters.iterations},
      {"train_steps", learner.counters.train_steps},
      {"dagger_steps", learner.counters.dagger_steps},
      {"wall_s", learner.counters.wall_s},
      {"wall_ms_per_train_step_incl_collection", ms_per_step},
      {"preset", o.preset},
      {"residual_base", base ? base->name() : std::string{}},
      {"scenario", scenario.name},
      {"eval_episodes", config.eval_episodes},
      {"policy", untrained ? std::string{} : (dir / "policy").string()},
      {"policy_best", best >= 0.0 ? (dir / "policy_best").string() : std::string{}},
      {"units", {{"rms", "lambda/D"}, {"ratio", "rms_integrator / rms_rl"}}}};
  if (environment.bench) summary["bench"] = bench_summary(*environment.bench, o.bench);
  if (skipped) {
    summary["final_evaluation"] = bench_lost ? "skipped: the bench stopped answering"
                                             : "skipped: the actor has learned nothing yet";
  }
  io::write_json(dir / "summary.json", summary);
  if (untrained) {
    std::printf("no policy: the actor has learned nothing yet (the run ended in the warm-up or the pre-training; "
                "rdpg.warmup_episodes = %lld)\n",
                static_cast<long long>(config.warmup_episodes));
  } else if (bench_lost) {
    std::printf("final policy -> %s (not evaluated: the bench stopped answering; run aorl evaluate --bench when it "
                "is back)\n",
                (dir / "policy").string().c_str());
  } else {
    std::printf("final policy: RMS %.4f lambda/D, integrator %.4f (%.2fx) -> %s\n", final_rms, baseline,
                baseline / final_rms, (dir / "policy").string().c_str());
  }
  if (best >= 0.0) {
    std::printf("best evaluated policy: RMS %.4f lambda/D at %lld iterations (%.2fx) -> %s\n", best,
                static_cast<long long>(best_iterations), baseline / best, (dir / "policy_best").string().c_str());
  }
  if (!o.no_report) render_report(dir);
  if (!completed) {
    std::printf("stopped at episode %lld of %lld (%s): continue with the same command and --resume\n",
                static_cast<long long>(learner.counters.episode), static_cast<long long>(config.episodes),
                StopSignals::requested() ? "signal" : "time budget");
    if (StopSignals::requested()) throw CLI::RuntimeError(128 + StopSignals::signal_number());
  }
}

}  // namespace

void add_train(CLI::App& app) {
  auto options = std::make_shared<TrainCommand>();
  CLI::App* cmd = app.add_subcommand(
      "train", "Train a controller on the loop: by default the hindsight least-squares learner (a linear policy, "
               "minutes), or the paper's RDPG (--learner rdpg); writes train_log.csv and DIR/policy");
  options->scenario.add_to(*cmd);
  cmd->add_option("--learner", options->learner,
                  "hindsight-ls (the default: closed-loop least squares toward the hindsight command, "
                  "docs/hindsight-ls.md) or "
                  "rdpg (the paper's agent; the default when --preset or --rdpg is given)")
      ->check(CLI::IsMember({"hindsight-ls", "rdpg"}));
  cmd->add_option("--ls", options->ls,
                  "Override a hindsight-ls key, e.g. --ls episodes=40 (repeatable; after the scenario's [hindsight_ls] "
                  "table; keys: docs/hindsight-ls.md)");
  CLI::Option* preset_option = cmd->add_option("--preset", options->preset,
                  "RDPG hyper-parameters: paper (as published, Table 2) or stabilised (paper + integrator-like "
                  "initialisation, critic warm-up, runaway termination; docs/rl.md)")
      ->check(CLI::IsMember({"paper", "stabilised"}))
      ->capture_default_str();
  CLI::Option* rdpg_option = cmd->add_option("--rdpg", options->rdpg,
                  "Override an RDPG key, e.g. --rdpg actor_lr=1e-4 (repeatable; applied after the scenario's [rdpg] "
                  "table)");
  cmd->add_option("--episodes", options->episodes,
                  "Episodes to collect in total (hindsight_ls.episodes or rdpg.episodes)");
  cmd->add_option("--time-budget", options->time_budget,
                  "Wall-clock budget of this run (the gain search included), s: training stops after the episode "
                  "that reaches it, with the checkpoint and the policy written (--resume continues)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", options->seed,
                  "Seed of the episodes, exploration and validation (hindsight_ls.seed), or of networks, "
                  "exploration, replay and episodes (rdpg.seed)")
      ->check(kSeedCheck);
  add_tune_seconds_option(*cmd, options->tune_seconds,
                          "Duration of each run of the integrator's gain search (the baseline, and the pre-training "
                          "gain unless rdpg.integrator_gain is set)");
  cmd->add_flag("--resume", options->resume, "Continue from DIR/checkpoint.pt if it exists");
  add_bench_option(*cmd, options->bench);
  add_no_report_option(*cmd, options->no_report);
  add_overwrite_option(*cmd, options->overwrite);
  cmd->add_option("--out", options->out, "Output folder")->required();

  cmd->callback([options, preset_option, rdpg_option] {
    // The budget counts from here: the gain search and the baseline are part of the run (13 min on an 18 Hz bench).
    const auto started = std::chrono::steady_clock::now();
    const bool rdpg_options = preset_option->count() > 0 || rdpg_option->count() > 0;
    // A run folder of another subcommand is not reused; a resumed or repeated training run is its own, and so is a
    // training run written before the folder marker existed (it has a train_log.csv).
    {
      const std::filesystem::path out(options->out);
      if (!std::filesystem::exists(out / kRunMarkerFile) && std::filesystem::exists(out / "train_log.csv")) {
        std::ofstream(out / kRunMarkerFile) << "train\n";
      }
    }
    claim_run_folder(options->out, "train", options->overwrite);
    const std::string learner_name =
        !options->learner.empty() ? options->learner : rdpg_options ? "rdpg" : "hindsight-ls";
    if (learner_name == "hindsight-ls") {
      if (rdpg_options) {
        fail("--preset and --rdpg are RDPG options: add --learner rdpg (or use --ls with hindsight-ls)");
      }
      LinearTrainRequest request;
      request.scenario = options->scenario;
      request.overrides = options->ls;
      request.episodes = options->episodes;
      request.seed = options->seed;
      request.time_budget = options->time_budget;
      request.tune_seconds = options->tune_seconds;
      request.resume = options->resume;
      request.bench = options->bench;
      request.no_report = options->no_report;
      request.out = options->out;
      request.started = started;
      train_hindsight_ls(request);
      return;
    }
    train_rdpg(*options, started);
  });
}

}  // namespace aorl::cli

#endif  // AORL_RL_COMMANDS
