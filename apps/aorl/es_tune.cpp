// aorl es-tune: fine-tune a trained policy's actor by an evolution strategy on the closed-loop residual (no critic).

#ifdef AORL_RL_COMMANDS

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <limits>

#include <fmt/format.h>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/es.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"
#include "rl_controller.hpp"

namespace aorl::cli {

namespace {

// SIGINT / SIGTERM: stop after the current iteration, with the policies and the summary written.
volatile std::sig_atomic_t g_es_stop = 0;

extern "C" void on_es_stop(int signal) {
  g_es_stop = signal;
  std::signal(signal, SIG_DFL);
  const char message[] = "\naorl: stopping after this iteration (press Ctrl-C again to quit at once)\n";
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, message, sizeof message - 1);
}

}  // namespace

void add_es_tune(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    std::string policy;
    std::string layers = "head";
    int iterations = 100;
    rl::EsConfig es;
    int eval_every = 5;
    double time_budget = 0.0;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "es-tune", "Fine-tune a trained policy by an evolution strategy on the closed-loop residual (no critic)");
  options->scenario.add_to(*cmd);
  cmd->add_option("--policy", options->policy, "Policy folder written by `aorl train` (DIR/policy)")->required();
  cmd->add_option("--layers", options->layers, "Parameters tuned: output (the output layer and a skip path), head "
                                               "(the layers after the LSTM) or all")
      ->check(CLI::IsMember({"output", "head", "all"}))
      ->capture_default_str();
  cmd->add_option("--iterations", options->iterations, "Iterations (each runs 2 x --pairs episodes)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--pairs", options->es.pairs, "Antithetic pairs of directions per iteration")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--sigma", options->es.sigma, "Perturbation standard deviation, parameter units")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--lr", options->es.learning_rate, "Adam step size, parameter units")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--episodes", options->es.episodes,
                  "Episodes of loop.episode_length frames per candidate (the same for all of an iteration)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--eval-every", options->eval_every, "Iterations between validations (and policy writes)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--eval-episodes", options->es.eval_episodes, "Validation episodes (fixed, never tuned on)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--seed", options->es.seed, "Seed of the directions and of the tuning episodes")
      ->check(kSeedCheck)
      ->capture_default_str();
  cmd->add_option("--time-budget", options->time_budget, "Stop after this many seconds (0 = no limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--out", options->out, "Output folder: DIR/policy (the last), DIR/policy_best (the best "
                                         "validated), DIR/es_curve.csv, DIR/summary.json")
      ->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario scenario = options->scenario.load();
    rl::EsConfig es = options->es;
    es.layers = rl::parse_es_layers(options->layers, "--layers");
    es.validate();
    const RunEnvironment environment = open_environment(scenario, "", {});
    loop::Environment& env = *environment.env;
    const RlController loaded = load_rl_controller(options->policy, "torch", env);  // checked against the scenario
    auto& policy = dynamic_cast<rl::RlPolicy&>(*loaded.controller);
    const auto file = rl::policy_file(options->policy);
    const rl::ArchiveHeader header = rl::read_header(file);
    const std::filesystem::path dir = prepare_output(options->out, scenario, "es-tune", options->overwrite);
    rl::EsTuner tuner(policy, env, es);
    const auto save = [&](const char* name) {
      rl::write_policy(dir / name, *policy.actor(), header.architecture, header.config_toml, policy.base());
    };

    const auto started = std::chrono::steady_clock::now();
    const auto elapsed = [started] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    };
    const double start_rms = tuner.validate();
    double best_rms = start_rms, last_validation = start_rms;
    std::int64_t best_iteration = 0, validated_at = 0;
    save("policy");
    save("policy_best");
    std::printf("es-tune: %lld parameters (%s), %d pairs, %zu-frame episodes; validation %.5f lambda/D at the start\n",
                static_cast<long long>(tuner.dimension()), options->layers.c_str(), es.pairs, env.episode_length(),
                start_rms);
    std::ofstream curve(dir / "es_curve.csv");
    curve << "iteration,rms_lambda_d,step_norm,validation_rms_lambda_d,wall_s\n";
    curve << fmt::format("0,,,{},0\n", start_rms) << std::flush;

    g_es_stop = 0;
    std::signal(SIGINT, on_es_stop);
    std::signal(SIGTERM, on_es_stop);
    const auto stop = [&] {
      return g_es_stop != 0 || (options->time_budget > 0.0 && elapsed() >= options->time_budget);
    };
    bool stopped = false;
    for (int k = 0; k < options->iterations; ++k) {
      if (stop()) {
        stopped = true;
        break;
      }
      const rl::EsIteration it = tuner.step();
      const bool validate = it.iteration % options->eval_every == 0 || k + 1 == options->iterations;
      double validation = std::numeric_limits<double>::quiet_NaN();
      std::string line = fmt::format("iteration {}/{}, {:.0f} s: candidates {:.5f} lambda/D, step {:.2e}",
                                     it.iteration, options->iterations, elapsed(), it.rms, it.step_norm);
      if (validate) {
        validation = last_validation = tuner.validate();
        validated_at = it.iteration;
        if (validation < best_rms) {
          best_rms = validation;
          best_iteration = it.iteration;
          save("policy_best");
        }
        save("policy");
        line += fmt::format(", validation {:.5f} ({:+.2f} % from the start)", validation,
                            100.0 * (validation / start_rms - 1.0));
      }
      curve << fmt::format("{},{},{},{},{}\n", it.iteration, it.rms, it.step_norm,
                           std::isnan(validation) ? std::string() : fmt::format("{}", validation), elapsed())
            << std::flush;
      std::printf("%s\n", line.c_str());
      std::fflush(stdout);
    }
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    // The last actor is DIR/policy; a stop between validations leaves it unvalidated and unwritten until here.
    double final_rms = last_validation;
    if (validated_at != tuner.iterations()) {
      final_rms = tuner.validate();
      save("policy");
      if (final_rms < best_rms) {
        best_rms = final_rms;
        best_iteration = tuner.iterations();
        save("policy_best");
      }
    }
    nlohmann::json summary{{"policy", std::filesystem::absolute(file).string()},
                           {"scenario", scenario.name},
                           {"layers", options->layers},
                           {"parameters", tuner.dimension()},
                           {"pairs", es.pairs},
                           {"sigma", es.sigma},
                           {"learning_rate", es.learning_rate},
                           {"episodes", es.episodes},
                           {"episode_frames", env.episode_length()},
                           {"seed", es.seed},
                           {"iterations", tuner.iterations()},
                           {"stopped_early", stopped},
                           {"validation_episodes", es.eval_episodes},
                           {"validation_rms_start", start_rms},
                           {"validation_rms_final", final_rms},
                           {"validation_rms_best", best_rms},
                           {"best_iteration", best_iteration},
                           {"wall_s", elapsed()},
                           {"units", {{"rms", "lambda/D"}}}};
    io::write_json(dir / "summary.json", summary);
    std::printf("validation %.5f -> %.5f lambda/D (best %.5f at iteration %lld) in %.0f s\n-> %s\n", start_rms,
                final_rms, best_rms, static_cast<long long>(best_iteration), elapsed(), dir.string().c_str());
  });
}

}  // namespace aorl::cli

#endif  // AORL_RL_COMMANDS
