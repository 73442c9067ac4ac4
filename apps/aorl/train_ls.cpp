#include "train_ls.hpp"

#ifdef AORL_RL_COMMANDS

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstdio>
#include <fstream>

#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_env.hpp"
#include "aorl/rl/hindsight_ls.hpp"
#include "aorl/rt/model.hpp"

namespace aorl::cli {

namespace {

constexpr const char* kLogHeader =
    "episode,collector,iterations,frames,runaway,rms_lambda_d,fit_residual,"
    "eval_rms_lambda_d,wall_s";

std::string log_row(const rl::HindsightLsEpisode& row, std::int64_t iterations) {
  return fmt::format("{},{},{},{},{},{:.6g},{:.6g},{:.6g},{:.3f}", row.episode, row.collector, iterations, row.frames,
                     row.runaway ? 1 : 0, row.rms_lambda_d, row.fit_residual, row.validation_rms, row.wall_s);
}

// DIR/policy.aorlrt and DIR/policy.json (what the policy is, for a reader of the folder).
void write_policy(const std::filesystem::path& dir, const rt::Model& model, const nlohmann::json& about) {
  std::filesystem::create_directories(dir);
  try {
    rt::save(model, dir / "policy.aorlrt");
  } catch (const rt::Error& e) {
    fail("{}", e.what());
  }
  io::write_json(dir / "policy.json", about);
}

}  // namespace

void train_hindsight_ls(const LinearTrainRequest& request) {
  if (request.resume) {
    fail("--resume continues an RDPG run; a hindsight-ls run takes minutes: run it again without --resume");
  }
  config::Scenario scenario = request.scenario.load();

  // The configuration: defaults, the scenario's [hindsight_ls] table, --ls, then the shortcuts.
  rl::HindsightLsConfig config;
  std::vector<std::string> overrides = request.overrides;
  if (request.episodes >= 0) overrides.push_back(fmt::format("episodes={}", request.episodes));
  if (!request.seed.empty()) overrides.push_back("seed=" + request.seed);
  const std::vector<std::string> given =
      rl::apply_hindsight_ls_table(config, scenario.extra_toml, scenario.name, overrides);
  // Training episodes of episode_frames, unless the episode length was set on the command line and episode_frames
  // was not.
  const bool length_set = std::any_of(request.scenario.overrides.begin(), request.scenario.overrides.end(),
                                      [](const std::string& o) { return o.rfind("loop.episode_length=", 0) == 0; });
  const bool frames_set = std::find(given.begin(), given.end(), "episode_frames") != given.end();
  if (config.episode_frames > 0 && (frames_set || !length_set)) {
    scenario.loop.episode_length = static_cast<int>(config.episode_frames);
  }

  const std::filesystem::path dir = prepare_output(request.out, scenario);
  {
    std::ofstream toml(dir / "hindsight_ls.toml");
    toml << config.to_toml();
  }
  const RunEnvironment environment = open_environment(scenario, request.bench, dir);
  loop::Environment& env = *environment.env;

  // The baseline: the optimal integrator (its gain flies the warm-up, its residual scales the exploration).
  const control::GainSearch search = recorded_gain_search(
      environment, scenario, request.tune_seconds, static_cast<std::uint64_t>(config.seed), dir / kGainSearchFile, {});
  // The loop's delay: the scenario's, or on a bench the delay its [bench] table describes (the simulator of a lab
  // preset flies the nominal delay; the bench draws each command's delay from [min_frames, max_frames]).
  rl::LoopFacts facts;
  facts.lag_frames = scenario.loop.lag_frames;
  facts.lag_jitter_frames = scenario.loop.lag_jitter_frames;
  if (environment.bench) {
    const lab::DelayParams& delay = environment.bench->params().delay;
    facts.lag_frames = delay.min_frames;
    facts.lag_jitter_frames = delay.max_frames - delay.min_frames;
  }
  facts.integrator_gain = search.gain;
  facts.integrator_rms = search.rms;
  rl::HindsightLs learner(config, env, facts);
  control::Integrator integrator(search.gain, 0.0, env.action_size());
  const double validation_baseline = rl::evaluate(env, integrator, learner.validation_seeds(), 0).rms;
  const auto& f = learner.features();
  std::printf(
      "hindsight-ls: %lld episodes of %zu frames (%lld by the integrator, g=%.3f), exploration %.3g rad; "
      "inputs: %lld per frame (%lld past measurements, averages over [%s] frames, segments at [%s]), lag "
      "%lld%s\n",
      static_cast<long long>(config.episodes), env.episode_length(), static_cast<long long>(config.warmup_episodes),
      search.gain, learner.sigma_rad(), static_cast<long long>(f.input_size()),
      static_cast<long long>(f.observation_history), fmt::format("{}", fmt::join(f.input_memory, ", ")).c_str(),
      fmt::format("{}", fmt::join(f.input_segments, ", ")).c_str(), static_cast<long long>(f.pseudo_open_loop),
      facts.lag_jitter_frames > 0 ? fmt::format("-{}", facts.lag_frames + facts.lag_jitter_frames).c_str() : "");
  std::printf("integrator on the validation episodes: RMS %.4f lambda/D\n", validation_baseline);
  std::fflush(stdout);

  // train, with the log written as it goes and a stop (signal, budget) after the current episode
  std::ofstream csv(dir / "train_log.csv");
  if (!csv) fail("cannot write {}", (dir / "train_log.csv").string());
  csv << kLogHeader << '\n';
  std::int64_t iterations = 0;
  const auto on_episode = [&](const rl::HindsightLsEpisode& row) {
    iterations += row.frames;
    csv << log_row(row, iterations) << '\n' << std::flush;
    const std::string fit = row.fit_residual >= 0.0 ? fmt::format(", fit residual {:.3g}", row.fit_residual) : "";
    const std::string validation = row.validation_rms >= 0.0
                                       ? fmt::format(", validation {:.4f} ({:.2f}x the integrator)", row.validation_rms,
                                                     validation_baseline / row.validation_rms)
                                       : "";
    std::printf("episode %lld/%lld (%s), %lld frames%s, %.0f s: rms %.4f lambda/D%s%s\n",
                static_cast<long long>(row.episode + 1), static_cast<long long>(config.episodes), row.collector.c_str(),
                static_cast<long long>(row.frames), row.runaway ? " (ran away)" : "", row.wall_s, row.rms_lambda_d,
                fit.c_str(), validation.c_str());
    std::fflush(stdout);
  };
  const double budget = request.time_budget;
  const auto started = request.started;
  const auto stop = [budget, started] {
    return StopSignals::requested() ||
           (budget > 0.0 &&
            std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() >= budget);
  };
  bool completed = false;
  {
    const StopSignals signals(kStopMessage);
    completed = learner.train(stop, on_episode);
  }

  // The final and the kept policy beside the integrator, on the evaluation episodes (seeds disjoint from the
  // validation's).
  const std::vector<std::uint64_t> seeds = learner.evaluation_seeds(config.validation_episodes);
  const double rms_integrator = rl::evaluate(env, integrator, seeds, 0).rms;
  nlohmann::json summary{{"learner", "hindsight-ls"},
                         {"scenario", scenario.name},
                         {"rms_integrator", rms_integrator},
                         {"integrator_gain", search.gain},
                         {"completed", completed},
                         {"stopped_by", completed ? "" : (StopSignals::requested() ? "signal" : "time budget")},
                         {"episodes", static_cast<std::int64_t>(learner.log().size())},
                         {"iterations", iterations},
                         {"wall_s", learner.log().empty() ? 0.0 : learner.log().back().wall_s},
                         {"eval_episodes", config.validation_episodes},
                         {"episode_frames", env.episode_length()},
                         {"units", {{"rms", "lambda/D"}, {"ratio", "rms_integrator / rms_rl"}}}};
  if (learner.fitted()) {
    const nlohmann::json about{{"learner", "hindsight-ls"},
                               {"scenario", scenario.name},
                               {"inputs", learner.features().input_size()},
                               {"lag_frames", learner.features().pseudo_open_loop},
                               {"description", learner.policy().description}};
    write_policy(dir / "policy", learner.policy(), about);
    const double rms_final = learner.evaluate(learner.policy(), seeds).rms;
    summary["rms_rl"] = rms_final;
    summary["ratio"] = rms_integrator / rms_final;
    summary["policy"] = (dir / "policy").string();
    std::printf("final policy: RMS %.4f lambda/D, integrator %.4f (%.2fx) on %lld evaluation episodes -> %s\n",
                rms_final, rms_integrator, rms_integrator / rms_final, static_cast<long long>(seeds.size()),
                (dir / "policy").string().c_str());
    if (learner.validated()) {
      write_policy(dir / "policy_best", learner.kept_policy(), about);
      const double rms_kept = learner.evaluate(learner.kept_policy(), seeds).rms;
      summary["rms_kept"] = rms_kept;
      summary["ratio_kept"] = rms_integrator / rms_kept;
      summary["best_eval_rms"] = rms_kept;
      summary["kept_validation_rms"] = learner.kept_validation_rms();
      summary["policy_best"] = (dir / "policy_best").string();
      std::printf(
          "kept policy (lowest validation RMS %.4f): RMS %.4f lambda/D (%.2fx) on the evaluation episodes "
          "-> %s\n",
          learner.kept_validation_rms(), rms_kept, rms_integrator / rms_kept, (dir / "policy_best").string().c_str());
    }
  } else {
    summary["rms_rl"] = nullptr;
    summary["final_evaluation"] = "skipped: no fit yet (the run ended in the warm-up)";
    std::printf("no policy: the run ended in the integrator's warm-up (hindsight_ls.warmup_episodes = %lld)\n",
                static_cast<long long>(config.warmup_episodes));
  }
  if (environment.bench) summary["bench"] = bench_summary(*environment.bench, request.bench);
  io::write_json(dir / "summary.json", summary);
  if (!request.no_report) render_report(dir);
  if (!completed) {
    std::printf("stopped at episode %zu of %lld (%s)\n", learner.log().size(), static_cast<long long>(config.episodes),
                StopSignals::requested() ? "signal" : "time budget");
    if (StopSignals::requested()) throw CLI::RuntimeError(128 + StopSignals::signal_number());
  }
}

}  // namespace aorl::cli

#endif  // AORL_RL_COMMANDS
