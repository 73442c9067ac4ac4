// aorl lab-sweep: the paper's varying-vibration lab measurement (section 4.3) on the bench emulator: for each vibration
// frequency, a fixed-gain integrator (and the open loop, and a trained policy where the build has LibTorch) runs
// 2000 frames in closed loop on a freshly started `aorl bench-emulator` process; the residual RMS against frequency
// goes to DIR/rms_vs_frequency.csv (frequency_hz, rms_integrator[, rms_rl], rms_open_loop), which `aorl report DIR`
// draws.

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <memory>

#include <fmt/format.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_config.hpp"
#include "aorl/lab/bench_env.hpp"
#include "aorl/lab/experiments.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"
#ifdef AORL_RL_COMMANDS
#include "aorl/rl/policy.hpp"
#endif

namespace aorl::cli {

void add_lab_sweep(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario{"lab-varying-vibration", {}};
    std::string frequencies = "0:1.8:0.1";
    double amplitude = 0.1;
    int frames = 2000;
    double gain = 0.6;
    std::uint64_t seed = 1;
    std::string policy;
    bool real_time = false;
    bool no_report = false;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "lab-sweep", "Residual RMS vs vibration frequency on the bench emulator (paper section 4.3): a fixed-gain "
                   "integrator, the open loop and optionally a policy, one emulator run per frequency");
  options->scenario.add_to(*cmd);
  cmd->add_option("--frequencies", options->frequencies, "start:stop:step or a list a,b,c, Hz")->capture_default_str();
  cmd->add_option("--amplitude", options->amplitude, "Vibration peak amplitude, lambda/D (paper: 1 SLM unit)")
      ->capture_default_str();
  cmd->add_option("--frames", options->frames, "Closed-loop frames per frequency and controller")
      ->check(CLI::Range(10, 100000000))
      ->capture_default_str();
  cmd->add_option("--gain", options->gain, "Integrator loop gain (paper: 0.6)")->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the vibration phase, delays and camera noise")->check(kSeedCheck)
      ->capture_default_str();
#ifdef AORL_RL_COMMANDS
  cmd->add_option("--policy", options->policy, "Also run this trained policy (DIR/policy of `aorl train`)");
#endif
  cmd->add_flag("--real-time", options->real_time,
                "Run the emulator at the scenario's rate instead of in lockstep (18 Hz: 2000 frames take 111 s)");
  add_no_report_option(*cmd, options->no_report);
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario base = options->scenario.load();
    const std::vector<double> frequencies = lab::parse_frequencies(options->frequencies);
    const std::filesystem::path dir = prepare_output(options->out, base, "lab-sweep", options->overwrite);
    const std::filesystem::path binary = lab::current_executable();

    struct Row {
      const char* key;
      std::unique_ptr<control::Controller> controller;
    };
    std::vector<Row> controllers;
    controllers.push_back({"integrator", std::make_unique<control::Integrator>(options->gain)});
#ifdef AORL_RL_COMMANDS
    if (!options->policy.empty()) {
      controllers.push_back({"rl", std::make_unique<rl::RlPolicy>(rl::RlPolicy::load(options->policy))});
    }
#endif
    controllers.push_back({"open_loop", std::make_unique<control::OpenLoop>()});

    Eigen::MatrixXd measured(static_cast<Eigen::Index>(frequencies.size()), 1 + controllers.size());
    Eigen::MatrixXd truth = measured;
    nlohmann::json points = nlohmann::json::array();
    for (std::size_t i = 0; i < frequencies.size(); ++i) {
      const double f = frequencies[i];
      const config::Scenario s = lab::sweep_scenario(base, f, options->amplitude, options->frames);
      const std::filesystem::path point = prepare_output((dir / fmt::format("f_{:.3f}", f)).string(), s);
      const std::string prefix = fmt::format("sweep{}_{}_", static_cast<long>(::getpid()), i);

      // A fresh emulator process per frequency, on this point's scenario.
      std::vector<std::string> args{"bench-emulator", "--scenario", (point / "scenario.toml").string(), "--prefix",
                                    prefix, "--seed", std::to_string(options->seed)};
      if (!options->real_time) args.insert(args.end(), {"--lockstep", "--lockstep-timeout", "5"});
      lab::ChildProcess emulator(binary, args, point / "emulator.log");

      const auto row = static_cast<Eigen::Index>(i);
      measured(row, 0) = truth(row, 0) = f;
      nlohmann::json entry{{"frequency_hz", f}};
      for (std::size_t c = 0; c < controllers.size(); ++c) {
        lab::BenchParams p = lab::parse_bench_params(s);
        p.telemetry_dir = (point / fmt::format("bench_{}", controllers[c].key)).string();
        lab::BenchEnvironment env(s, p, prefix);
        progress_line(fmt::format("lab-sweep: {:.3f} Hz, {}", f, controllers[c].key));
        const control::Telemetry t = control::run_closed_loop(env, *controllers[c].controller, options->seed,
                                                        static_cast<std::size_t>(options->frames));
        write_telemetry(point, std::string("telemetry_") + controllers[c].key, t);
        const double rms_measured = stats::rms(t.observation).total;
        const double rms_true = stats::rms(t.residual).total;
        measured(row, static_cast<Eigen::Index>(c + 1)) = rms_measured;
        truth(row, static_cast<Eigen::Index>(c + 1)) = rms_true;
        entry[controllers[c].key] = {{"rms", rms_measured},
                                     {"rms_true", rms_true},
                                     {"timeouts", env.faults().timeouts},
                                     {"missed_frames", env.faults().missed_frames},
                                     {"runaway_frames", t.runaway_frames}};
      }
      emulator.stop();
      points.push_back(entry);
      progress_done();
      std::printf("%6.3f Hz:", f);
      for (std::size_t c = 0; c < controllers.size(); ++c) {
        std::printf("  %s %.5f", controllers[c].key, measured(row, static_cast<Eigen::Index>(c + 1)));
      }
      std::printf("  lambda/D RMS\n");
      std::fflush(stdout);
    }

    std::vector<std::string> columns{"frequency_hz"};
    for (const Row& r : controllers) columns.push_back(std::string("rms_") + r.key);
    io::write_csv(dir / "rms_vs_frequency.csv", columns, measured);
    io::write_csv(dir / "rms_vs_frequency_true.csv", columns, truth);
    nlohmann::json summary{{"experiment", "varying vibration, residual RMS vs frequency (paper section 4.3)"},
                           {"scenario", base.name},
                           {"gain", options->gain},
                           {"amplitude_lambda_d", options->amplitude},
                           {"frames", options->frames},
                           {"seed", options->seed},
                           {"lockstep", !options->real_time},
                           {"points", points},
                           {"units", {{"rms", "lambda/D, of the measured COG (rms_true: of the true residual)"}}}};
    // The paper's claim (section 4.3): the learned controller lowers the RMS at every frequency.
    const auto rl =
        std::find_if(controllers.begin(), controllers.end(), [](const Row& r) { return std::string(r.key) == "rl"; });
    if (rl != controllers.end()) {
      const auto column = static_cast<Eigen::Index>(rl - controllers.begin()) + 1;
      std::vector<double> not_below;
      for (Eigen::Index row = 0; row < measured.rows(); ++row) {
        if (!(measured(row, column) < measured(row, 1))) not_below.push_back(measured(row, 0));
      }
      const std::size_t below = frequencies.size() - not_below.size();
      std::printf("RL below the integrator at %zu of %zu frequencies%s%s\n", below, frequencies.size(),
                  not_below.empty() ? "" : "; not at (Hz): ", fmt::format("{:g}", fmt::join(not_below, ", ")).c_str());
      summary["rl_below_integrator"] = {
          {"frequencies", below}, {"of", frequencies.size()}, {"not_below_hz", not_below}};
    }
    io::write_json(dir / "summary.json", summary);
    std::printf("-> %s\n", (dir / "rms_vs_frequency.csv").c_str());
    if (!options->no_report) render_report(dir);
  });
}

}  // namespace aorl::cli
