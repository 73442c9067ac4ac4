// aorl tune-integrator: find the integrator gain with the lowest residual RMS.

#include "aorl/control/integrator.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/io/files.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"

namespace aorl::cli {

void add_tune_integrator(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    double seconds = 0.0;  // 0: tune_seconds_for(), as the other commands' searches
    std::uint64_t seed = 1;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "tune-integrator",
      "Find the optimal integrator gain (lowest RMS over a closed-loop run, same realization each gain)");
  options->scenario.add_to(*cmd);
  cmd->add_option("--seconds", options->seconds,
                  "Closed-loop duration per gain, s (default: 1 s or 500 frames, whichever is longer; at least 20 "
                  "draws of a varying vibration)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", options->seed, "Seed of the disturbance realization")
      ->check(kSeedCheck)->capture_default_str();
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario scenario = options->scenario.load();
    const double seconds = tune_seconds_for(scenario, options->seconds, false);
    warn_if_few_draws(scenario, frames_for(scenario, seconds), "give a longer --seconds");
    const std::filesystem::path dir = prepare_output(options->out, scenario, "tune-integrator", options->overwrite);
    progress_line("tuning the integrator gain...");
    const control::GainSearch search = control::tune_integrator(scenario, seconds, options->seed);
    progress_done();

    Eigen::MatrixXd scan(static_cast<Eigen::Index>(search.gains.size()), 2);
    for (std::size_t i = 0; i < search.gains.size(); ++i) {
      scan(static_cast<Eigen::Index>(i), 0) = search.gains[i];
      scan(static_cast<Eigen::Index>(i), 1) = search.rms_values[i];
    }
    io::write_csv(dir / "gain_scan.csv", {"gain", "rms"}, scan);
    const nlohmann::json summary{{"gain", search.gain},
                                 {"rms", search.rms},
                                 {"seconds", seconds},
                                 {"seed", options->seed},
                                 {"scenario", scenario.name},
                                 {"gain_limit", stats::integrator_gain_limit(scenario.loop.lag_frames)},
                                 {"gains_tried", search.gains.size()},
                                 {"units", {{"rms", "lambda/D"}, {"gain", "dimensionless loop gain"}}}};
    io::write_json(dir / "summary.json", summary);
    std::printf("optimal integrator on %s: gain %.3f, RMS %.4f lambda/D (%zu gains tried) -> %s\n",
                scenario.name.c_str(), search.gain, search.rms, search.gains.size(), dir.string().c_str());
  });
}

}  // namespace aorl::cli
