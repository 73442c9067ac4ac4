// aorl bound: the lowest residual RMS any causal controller can reach on a scenario, beside the optimal integrator.

#include <cstdio>

#include <fmt/format.h>

#include "aorl/analysis/bound.hpp"
#include "aorl/io/files.hpp"
#include "commands.hpp"
#include "common.hpp"

namespace aorl::cli {

void add_bound(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    analysis::BoundOptions bound;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "bound",
      "The lowest RMS any causal controller can reach (the lag-step prediction error), and the optimal integrator");
  options->scenario.add_to(*cmd);
  cmd->add_option("--psd-floor", options->bound.psd_floor,
                  "Zero bands of the spectrum (the power law's cut) are raised to this fraction of its peak")
      ->check(CLI::Range(1e-300, 1.0))
      ->capture_default_str();
  cmd->add_option("--grid", options->bound.grid_points, "Frequencies of the two-sided spectral grid")
      ->check(CLI::Range(64, 1 << 24))
      ->capture_default_str();
  cmd->add_option("--memory", options->bound.memories_frames,
                  "Memories (frames) for the exact finite-memory bounds (repeatable)")
      ->capture_default_str();
  cmd->add_option("--estimate-frames", options->bound.estimate_frames,
                  "Open-loop frames whose PSD models sources without an analytic spectrum (varying vibration, replay)")
      ->check(CLI::Range(512, 1 << 26))
      ->capture_default_str();
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario scenario = options->scenario.load();
    const std::filesystem::path dir = prepare_output(options->out, scenario, "bound", options->overwrite);
    const analysis::ScenarioBound b = analysis::scenario_bound(scenario, options->bound);

    // The bound's residual PSD and the continuous disturbance PSD on a 4096-point one-sided grid.
    const Eigen::VectorXd f = Eigen::VectorXd::LinSpaced(2049, 0.0, 0.5 * b.rate_hz);
    Eigen::MatrixXd table(f.size(), 5);
    table.col(0) = f;
    for (std::size_t axis = 0; axis < 2; ++axis) {
      const Eigen::MatrixXd psd = analysis::resample_psd(b, axis, f);
      table.col(1 + static_cast<Eigen::Index>(axis)) = psd.col(0);
      table.col(3 + static_cast<Eigen::Index>(axis)) = psd.col(1);
    }
    io::write_csv(dir / "bound_psd.csv", {"frequency_hz", "bound_x", "bound_y", "disturbance_x", "disturbance_y"},
                        table);

    nlohmann::json summary = analysis::to_json(b);
    summary["scenario"] = scenario.name;
    summary["rate_hz"] = b.rate_hz;
    summary["grid_points"] = options->bound.grid_points;
    summary["units"] = {{"rms", "lambda/D"},
                        {"variance", "(lambda/D)^2"},
                        {"psd", "(lambda/D)^2/Hz, one-sided"},
                        {"integrator_gain", "dimensionless loop gain"}};
    summary["notes"] =
        "Stationary bound: the error of the best predictor of the disturbance lag frames ahead from its infinite past "
        "(Kolmogorov-Szego and Wold), sinusoidal lines perfectly predictable, sensor noise white. integrator_rms is "
        "the optimal integrator on the same spectral model. With a jittering lag (loop.lag_jitter_frames) the bound "
        "is that of the lag mixture for a controller that knows the past disturbance (a floor), no residual PSD is "
        "computed (bound_psd.csv has NaN there) and the integrator is tuned by simulation (integrator_method). See "
        "docs/controllers.md.";
    io::write_json(dir / "summary.json", summary);

    const int longest = b.horizon_frames + b.lag_jitter_frames;
    const std::string lag = b.lag_jitter_frames > 0 ? fmt::format("lag {}-{} frames", b.horizon_frames, longest)
                                                    : fmt::format("lag {} frames", b.horizon_frames);
    const std::string integrator =
        b.integrator_method == "simulated" ? fmt::format(", simulated {:.0f} s", b.integrator_seconds) : "";
    std::printf("%s, %s (%s): bound %.4f lambda/D, optimal integrator %.4f (gain %.3f%s): %.1f%% lower\n",
                scenario.name.c_str(), lag.c_str(), b.method.c_str(), b.bound_rms, b.integrator_rms, b.integrator_gain,
                integrator.c_str(), summary["reduction_percent"].get<double>());
    for (std::size_t i = 0; i < b.memories_frames.size(); ++i) {
      std::printf("  memory %5d frames: %.4f lambda/D\n", b.memories_frames[i], b.finite_memory_rms[i]);
    }
    std::printf("-> %s\n", dir.string().c_str());
  });
}

}  // namespace aorl::cli
