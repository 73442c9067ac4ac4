// aorl evaluate: a trained policy in closed loop without exploration, beside the optimal integrator tuned on the same
// scenario and the open loop, all on the same disturbance realization.

#ifdef AORL_RL_COMMANDS

#include <cstdio>
#include <memory>

#include <fmt/format.h>

#include "aorl/control/integrator.hpp"
#include "aorl/control/supervisor.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_env.hpp"
#include "aorl/rl/policy.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"
#include "rl_controller.hpp"

namespace aorl::cli {

void add_evaluate(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    std::string policy;
    std::string runtime = "torch";
    double seconds = 10.0;
    double tune_seconds = 0.0;  // 0: tune_seconds_for()
    double gain = -1.0;         // < 0: the optimal gain, searched first
    std::uint64_t seed = 1;
    std::string bench;
    double supervise = 0.0;  // lambda/D; 0 = off
    std::size_t supervise_frames = 10;
    bool no_report = false;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "evaluate", "Run a trained policy beside the optimal integrator and the open loop on one realization");
  options->scenario.add_to(*cmd);
  cmd->add_option("--policy", options->policy, "Policy folder written by `aorl train` (DIR/policy)")->required();
  cmd->add_option("--runtime", options->runtime, kRuntimeHelp)
      ->check(CLI::IsMember({"torch", "rt"}))
      ->capture_default_str();
  cmd->add_option("--seconds", options->seconds, "Closed-loop duration, s (one episode)")->capture_default_str();
  add_tune_seconds_option(*cmd, options->tune_seconds, "Duration of each run of the integrator's gain search");
  cmd->add_option("--gain", options->gain,
                  "Gain of the reference integrator (on a bench a search takes 28 runs of --tune-seconds); default: "
                  "the optimal gain, from the training's DIR/gain_search.json when it is of the same search "
                  "(scenario, bench, --tune-seconds, --seed), else searched first")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", options->seed, "Seed of the disturbance realization")
      ->check(kSeedCheck)->capture_default_str();
  add_bench_option(*cmd, options->bench);
  cmd->add_option("--supervise", options->supervise,
                  "Hand the loop to the tuned integrator while any |observation| exceeds this, lambda/D, and back "
                  "after --supervise-frames frames within it (docs/controllers.md, \"The supervisor\"); 0 = off")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--supervise-frames", options->supervise_frames,
                  "In-range frames before the supervised policy gets the loop back")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  add_no_report_option(*cmd, options->no_report);
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario scenario = options->scenario.load();
    const std::size_t frames = frames_for(scenario, options->seconds);
    config::Scenario run = scenario;
    run.loop.episode_length = static_cast<int>(frames);
    // The simulator (a bad policy is then reported before DIR is made), or a bench through its streams, which
    // records into DIR.
    std::filesystem::path dir;
    if (!options->bench.empty()) dir = prepare_output(options->out, scenario, "evaluate", options->overwrite);
    const RunEnvironment environment = open_environment(run, options->bench, dir);
    loop::Environment& env = *environment.env;
    RlController policy = load_rl_controller(options->policy, options->runtime, env);
    if (dir.empty()) dir = prepare_output(options->out, scenario, "evaluate", options->overwrite);

    // The search, unless the policy's training recorded the same one (its folder holds DIR/policy, DIR/policy_best).
    double gain = options->gain;
    const bool searched = gain <= 0.0;
    if (searched) {
      std::filesystem::path training_dir = std::filesystem::absolute(options->policy);
      if (std::filesystem::is_regular_file(training_dir)) training_dir = training_dir.parent_path();
      training_dir = training_dir.parent_path();
      gain = recorded_gain_search(environment, scenario, options->tune_seconds, options->seed, dir / kGainSearchFile,
                                  training_dir / kGainSearchFile)
                 .gain;
    }

    control::OpenLoop open_loop;
    control::Integrator integrator(gain, 0.0, env.action_size());
    // The supervisor's fallback is the integrator row's controller: the rows run one after the other, each reset.
    std::unique_ptr<control::Supervisor> supervisor;
    control::Controller* rl_controller = policy.controller.get();
    if (options->supervise > 0.0) {
      supervisor = std::make_unique<control::Supervisor>(
          *rl_controller, integrator, control::SupervisorConfig{options->supervise, options->supervise_frames},
          env.action_size());
      rl_controller = supervisor.get();
    }
    struct Row {
      const char* key;
      control::Controller* controller;
      control::Telemetry telemetry;
    };
    std::vector<Row> rows{
        {"open_loop", &open_loop, {}}, {"integrator", &integrator, {}}, {"rl", rl_controller, {}}};
    for (Row& row : rows) {
      row.telemetry = control::run_closed_loop(env, *row.controller, options->seed, frames, [&](std::size_t k) {
        progress_line(fmt::format("evaluate {}: {}/{} frames", row.key, k, frames));
      });
      progress_done();
      if (environment.bench) lab::require_valid_frames(environment.bench->faults(), options->bench);
      write_telemetry(dir, std::string("telemetry_") + row.key, row.telemetry);
      write_residual_psd(dir, std::string("psd_") + row.key, row.telemetry);
    }

    const nlohmann::json open = rms_json(rows[0].telemetry.residual);
    const nlohmann::json integ = rms_json(rows[1].telemetry.residual);
    const nlohmann::json rl = rms_json(rows[2].telemetry.residual);
    const double rms_rl = rl["rms"].get<double>();
    const double rms_integrator = integ["rms"].get<double>();
    nlohmann::json summary{
        {"rms_rl", rms_rl},
        {"rms_rl_x", rl["rms_x"]},
        {"rms_rl_y", rl["rms_y"]},
        {"rms_integrator", rms_integrator},
        {"rms_integrator_x", integ["rms_x"]},
        {"rms_integrator_y", integ["rms_y"]},
        {"rms_open_loop", open["rms"]},
        {"rms_open_loop_x", open["rms_x"]},
        {"rms_open_loop_y", open["rms_y"]},
        {"integrator_gain", gain},
        {"integrator_gain_searched", searched},
        {"ratio", rms_integrator / rms_rl},
        {"rl_runaway_frames", rows[2].telemetry.runaway_frames},
        {"policy", std::filesystem::absolute(options->policy).string()},
        {"scenario", scenario.name},
        {"seed", options->seed},
        {"seconds", options->seconds},
        {"units", {{"rms", "lambda/D"}, {"ratio", "rms_integrator / rms_rl"}}}};
    summary.update(policy.describe());
    if (supervisor) {
      const auto& c = supervisor->counters();
      summary["supervisor"] = {{"observation_limit_lambda_d", options->supervise},
                               {"recover_frames", options->supervise_frames},
                               {"fallback", "integrator"},
                               {"takeovers", c.takeovers},
                               {"fallback_frames", c.fallback_frames},
                               {"frames", c.frames}};
    }
    if (environment.bench) summary["bench"] = bench_summary(*environment.bench, options->bench);
    io::write_json(dir / "summary.json", summary);
    std::printf("%s, %.1f s, seed %llu:\n", scenario.name.c_str(), options->seconds,
                static_cast<unsigned long long>(options->seed));
    std::printf("  open loop            RMS %.4f lambda/D\n", open["rms"].get<double>());
    std::printf("  integrator (g=%.3f)  RMS %.4f lambda/D\n", gain, rms_integrator);
    const double ratio = rms_integrator / rms_rl;
    std::printf("  learned policy       RMS %.4f lambda/D   (%.2fx %s than the integrator)\n", rms_rl,
                ratio >= 1.0 ? ratio : 1.0 / ratio, ratio >= 1.0 ? "lower" : "higher");
    if (!policy.residual_base.empty()) {
      std::printf("    (a residual policy: the actor corrects the %s controller it carries)\n",
                  policy.residual_base.c_str());
    }
    if (supervisor) {
      const auto& c = supervisor->counters();
      std::printf("    supervised: the integrator took over %llu times, %llu of %llu frames (|o| > %.3g lambda/D)\n",
                  static_cast<unsigned long long>(c.takeovers), static_cast<unsigned long long>(c.fallback_frames),
                  static_cast<unsigned long long>(c.frames), options->supervise);
    }
    std::printf("-> %s\n", dir.string().c_str());
    if (!options->no_report) render_report(dir);
  });
}

}  // namespace aorl::cli

#endif  // AORL_RL_COMMANDS
