// aorl simulate: run one controller in closed loop and write its residuals, commands, PSD and summary.

#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

#include "aorl/control/integrator.hpp"
#include "aorl/control/lqg.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_env.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"
#include "highorder.hpp"
#include "rl_controller.hpp"

namespace aorl::cli {

void add_simulate(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    std::string controller = "integrator";
    std::string policy;
    std::string runtime = "torch";
    double gain = -1.0;
    double leak = 0.0;
    double seconds = 10.0;
    double tune_seconds = 0.0;  // 0: tune_seconds_for()
    int history = 64;
    std::vector<double> averages;
    bool startup = false;
    double id_seconds = 0.0;  // 0: id_seconds_for()
    std::int64_t id_seed = -1;
    std::uint64_t seed = 1;
    std::string bench;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("simulate", "Run a controller in closed loop; write telemetry, PSD and summary");
  options->scenario.add_to(*cmd);
  cmd->add_option("--controller", options->controller,
                  "none | integrator | lqg | predictive | rl (a trained policy, needs --policy); on a high-order "
                  "scenario none | integrator | modal-gains | predictive")
      ->check(CLI::IsMember({"none", "integrator", "lqg", "predictive", "rl", "modal-gains"}))
      ->capture_default_str();
  cmd->add_option("--policy", options->policy,
                  "Policy folder written by `aorl train` (DIR/policy) for --controller rl");
  cmd->add_option("--runtime", options->runtime, kRuntimeHelp)
      ->check(CLI::IsMember({"torch", "rt"}))
      ->capture_default_str();
  cmd->add_option("--gain", options->gain, "Integrator loop gain, > 0; default: the optimal gain, tuned first")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            char* end = nullptr;
            const double g = std::strtod(text.c_str(), &end);
            const bool ok = !text.empty() && *end == '\0' && std::isfinite(g) && g > 0.0;
            return ok ? std::string() : "'" + text + "' is not a loop gain: a finite number > 0";
          },
          "GAIN"));
  cmd->add_option("--leak", options->leak, "Integrator leak per frame (0 = pure integrator)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--seconds", options->seconds, "Closed-loop duration, s (one episode)")->capture_default_str();
  add_tune_seconds_option(*cmd, options->tune_seconds, "Duration of each run of the gain search");
  cmd->add_option("--seed", options->seed, "Seed of the disturbance and noise realization")
      ->check(kSeedCheck)->capture_default_str();
  cmd->add_option("--history", options->history, "Past frames used by --controller predictive")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  add_predictive_startup_option(*cmd, options->startup);
  add_predictive_averages_option(*cmd, options->averages);
  add_id_seconds_option(*cmd, options->id_seconds);
  cmd->add_option("--id-seed", options->id_seed, "Seed of that identification run (default: seed + 1000)");
  add_bench_option(*cmd, options->bench);
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options, cmd] {
    config::Scenario scenario = options->scenario.load();
    const std::size_t frames = frames_for(scenario, options->seconds);
    if (scenario.telescope) {  // a high-order scenario: its modal baselines (highorder.hpp)
      if (options->controller == "lqg" || options->controller == "rl") {
        fail("--controller {} does not run on the high-order scenario '{}' (none, integrator, modal-gains, "
             "predictive)", options->controller, scenario.name);
      }
      const control::ModalBaselineOptions modal =
          highorder_options(*cmd, scenario, id_seed_for(options->seed, options->id_seed));
      const std::filesystem::path dir = prepare_output(options->out, scenario, "simulate", options->overwrite);
      simulate_highorder(scenario, options->controller, modal, options->seconds, options->seed, dir);
      return;
    }
    if (options->controller == "modal-gains") {
      fail("--controller modal-gains runs on a high-order scenario only ('{}' is a tip/tilt loop)", scenario.name);
    }
    if ((options->controller == "rl") != !options->policy.empty()) {
      fail("--policy goes with --controller rl (and --controller rl needs --policy)");
    }
    const std::filesystem::path dir = prepare_output(options->out, scenario, "simulate", options->overwrite);

    config::Scenario run = scenario;
    run.loop.episode_length = static_cast<int>(frames);
    const RunEnvironment environment = open_environment(run, options->bench, dir);
    loop::Environment& env = *environment.env;

    std::unique_ptr<control::Controller> controller;
    RlController rl;
    double gain = 0.0;
    nlohmann::json identification;  // the fit of lqg and predictive
    if (options->controller == "rl") {
      rl = load_rl_controller(options->policy, options->runtime, env);
      controller = std::move(rl.controller);
    } else if (options->controller == "integrator") {
      gain = options->gain;
      if (gain < 0.0) {
        gain = recorded_gain_search(environment, scenario, options->tune_seconds, options->seed, dir / kGainSearchFile,
                                    {})
                   .gain;
      }
      controller = std::make_unique<control::Integrator>(gain, options->leak);
    } else if (options->controller == "lqg" || options->controller == "predictive") {
      // Fitted on an identification run with another seed than the evaluation (see docs/controllers.md).
      const std::uint64_t id_seed = id_seed_for(options->seed, options->id_seed);
      const bool predictive = options->controller == "predictive";
      const control::PredictorOptions predictor_options =
          cli::predictor_options(options->history, options->startup, options->averages);
      const double id_seconds =
          id_seconds_for(scenario, options->id_seconds, predictive ? memory_frames(predictor_options) : 0);
      identification = {{"seed", id_seed}, {"seconds", id_seconds}};
      progress_line("identification run...");
      if (options->controller == "lqg") {
        controller = std::make_unique<control::Lqg>(control::fit_lqg(scenario, id_seconds, id_seed));
      } else {
        identification["history_frames"] = options->history;
        identification["startup"] = options->startup;
        identification["average_frames"] = options->averages;
        controller = std::make_unique<control::PredictiveController>(
            control::fit_predictive(scenario, id_seconds, id_seed, predictor_options));
      }
      progress_done();
    } else {
      controller = std::make_unique<control::OpenLoop>();
    }

    const control::Telemetry telemetry =
        control::run_closed_loop(env, *controller, options->seed, frames,
                              [&](std::size_t k) { progress_line(fmt::format("simulate: {}/{} frames", k, frames)); });
    progress_done();
    if (environment.bench) lab::require_valid_frames(environment.bench->faults(), options->bench);

    write_telemetry(dir, "telemetry", telemetry);
    write_residual_psd(dir, "residual_psd", telemetry);
    nlohmann::json summary = rms_json(telemetry.residual);
    summary["controller"] = options->controller;
    const bool integrator = options->controller == "integrator";  // the one controller with a loop gain
    summary["gain"] = integrator ? nlohmann::json(gain) : nlohmann::json();
    summary["leak"] = options->leak;
    summary["seed"] = options->seed;
    summary["seconds"] = options->seconds;
    summary["frames"] = frames;
    summary["scenario"] = scenario.name;
    summary["runaway_frames"] = telemetry.runaway_frames;
    summary["units"] = {{"rms", "lambda/D"}, {"gain", "dimensionless loop gain"}};
    if (!identification.is_null()) summary["identification"] = identification;
    if (environment.bench) {
      summary["bench"] = bench_summary(*environment.bench, options->bench);
      summary["bench"]["rms_measured"] = rms_json(telemetry.observation);
    }
    if (options->controller == "rl") {
      summary["policy"] = std::filesystem::absolute(options->policy).string();
      summary.update(rl.describe());
    }
    io::write_json(dir / "summary.json", summary);
    const std::string with_gain = integrator ? fmt::format(", gain {:.3f}", gain) : "";
    std::printf("%s on %s: RMS %.4f lambda/D (x %.4f, y %.4f)%s -> %s\n", options->controller.c_str(),
                scenario.name.c_str(), summary["rms"].get<double>(), summary["rms_x"].get<double>(),
                summary["rms_y"].get<double>(), with_gain.c_str(), dir.string().c_str());
  });
}

}  // namespace aorl::cli
