#pragma once
// Pieces shared by the subcommands: scenario options, output folders, telemetry and PSD files, progress.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "aorl/config/scenario.hpp"
#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/lab/bench_env.hpp"

namespace aorl::cli {

/// --scenario and --set, shared by every subcommand that runs a scenario.
struct ScenarioOptions {
  std::string scenario = "vibrations";
  std::vector<std::string> overrides;

  void add_to(CLI::App& app);
  config::Scenario load() const;
};

/// Creates the output folder (and parents) and writes the resolved scenario to DIR/scenario.toml.
std::filesystem::path prepare_output(const std::string& out, const config::Scenario& scenario);

/// The marker of a run folder: DIR/.aorl-run holds the name of the subcommand that wrote the run.
inline constexpr const char* kRunMarkerFile = ".aorl-run";

/// Refuses (aorl::Error naming the folder) an output folder that holds a run of another subcommand, or an unmarked
/// run (DIR/summary.json or DIR/scenario.toml without DIR/.aorl-run: written before the marker),
/// unless `overwrite`, which empties the folder first; then marks the folder as a run of `command`. A rerun of the
/// same subcommand replaces its own files.
void claim_run_folder(const std::filesystem::path& dir, const std::string& command, bool overwrite);

/// claim_run_folder(), then prepare_output(out, scenario).
std::filesystem::path prepare_output(const std::string& out, const config::Scenario& scenario,
                                     const std::string& command, bool overwrite);

/// --overwrite: let claim_run_folder() replace a run of another subcommand in the --out folder.
void add_overwrite_option(CLI::App& app, bool& overwrite);

/// Writes telemetry as DIR/<stem>.csv and DIR/<stem>.fits with columns t_s, dist_x/y, res_x/y, obs_x/y (lambda/D),
/// cmd_x/y, dm_x/y (rad RMS), reward.
void write_telemetry(const std::filesystem::path& dir, const std::string& stem, const control::Telemetry& telemetry);

/// Writes the Welch PSD of the residual (columns frequency_hz, psd_x, psd_y in (lambda/D)^2/Hz) to DIR/<stem>.csv.
void write_residual_psd(const std::filesystem::path& dir, const std::string& stem, const control::Telemetry& telemetry);

/// RMS fields {rms, rms_x, rms_y} of a residual, lambda/D.
nlohmann::json rms_json(const Eigen::Ref<const Eigen::MatrixXd>& residual);

/// Whether progress lines should be shown (standard error is a terminal).
bool show_progress();

/// Prints a progress line that overwrites itself on a terminal (no-op otherwise).
void progress_line(const std::string& text);

/// Ends a progress line.
void progress_done();

/// Number of frames in `seconds` at the scenario's loop rate (at least 1).
std::size_t frames_for(const config::Scenario& scenario, double seconds);

/// --bench PREFIX, shared by simulate, train and evaluate: run on a lab bench (or `aorl bench-emulator`) through
/// ImageStreamIO streams instead of the simulator.
void add_bench_option(CLI::App& app, std::string& prefix);

/// The environment of a run: the simulator of `scenario`, or with a --bench prefix the bench behind its streams
/// (lab::open_bench_for_run: its telemetry in out_dir/bench_telemetry and its [bench] table in out_dir/bench.toml).
struct RunEnvironment {
  std::unique_ptr<loop::Environment> env;
  lab::BenchEnvironment* bench = nullptr;  ///< The bench, when running on one.
};
RunEnvironment open_environment(const config::Scenario& scenario, const std::string& bench_prefix,
                                const std::filesystem::path& out_dir);

/// Adds --tune-seconds (`help` says what the search is for). 0, the default, means 1 s or 500 frames, whichever is
/// longer (a fixed 1 s would be 18 frames on the 18 Hz lab presets), and in the simulator at least 20 draws of a
/// varying vibration (one draw would tune the gain to that draw's amplitude and frequency alone).
void add_tune_seconds_option(CLI::App& app, double& seconds, const std::string& help);

/// The length of each run of the gain search, s: `requested`, or the default above for 0. A bench keeps the 500-frame
/// default (20 draws would be 28 runs of 10,000 frames, over 4 hours at 18 Hz); tune_gain() warns when a run covers
/// fewer than 20 draws.
double tune_seconds_for(const config::Scenario& scenario, double requested, bool on_bench);

/// Warns on stderr when a gain-search run of `frames` covers fewer than 20 draws of the scenario's varying vibration
/// (the gain is then tuned to those draws), ending with `remedy` (the command's options); silent otherwise.
void warn_if_few_draws(const config::Scenario& scenario, std::size_t frames, const char* remedy);

/// Adds --id-seconds, the identification run of LQG and the predictive controller. 0, the default, means the longest
/// of 20 s, 8192 frames and 60 frames per past frame of the predictive controller's history: 20 s would be 360 frames
/// on the 18 Hz lab presets, too few to resolve their vibrations (LQG found none there and was 4.6x worse than with
/// 8192 frames), and a 1000-frame predictor fitted on 20 s was 28.5 % below the integrator on the power law, on 60 s
/// 29.8 % (benchmarks/RESULTS.md: most of the shorter fit's misfit is the noise of its coefficients).
void add_id_seconds_option(CLI::App& app, double& seconds);

/// Adds --startup: the predictive controller fits predictors of 1, 2, 4, ... frames for the frames after an episode
/// start where fewer than --history frames have been seen (PredictorOptions::startup); off by default.
void add_predictive_startup_option(CLI::App& app, bool& startup);

/// Adds --averages: time constants (frames) of exponential averages of the whole past that the predictive controller
/// uses beside its --history past values (PredictorOptions::average_frames).
void add_predictive_averages_option(CLI::App& app, std::vector<double>& average_frames);

/// The predictive controller's fitting options of the CLI: `history` past values, startup predictors, `averages`, and
/// the ridge for them (control::kAveragesRegularization with averages, else PredictorOptions' default).
control::PredictorOptions predictor_options(int history, bool startup, std::vector<double> averages);

/// The past a predictor reaches, frames: its history or its longest average, for id_seconds_for().
std::int64_t memory_frames(const control::PredictorOptions& options);

/// The length of the identification run, s: `requested`, or the default above for 0 (`history_frames`: the
/// predictive controller's, 0 without one).
double id_seconds_for(const config::Scenario& scenario, double requested, std::int64_t history_frames = 0);

/// The seed of the identification run: `requested`, or for a negative one `seed` + 1000, so that LQG and the
/// predictive controller are not fitted on the realization they are run on.
std::uint64_t id_seed_for(std::uint64_t seed, std::int64_t requested = -1);

/// The file a gain search is recorded in, in a run's folder.
inline constexpr const char* kGainSearchFile = "gain_search.json";
/// The runs of a bench's gain search so far, beside kGainSearchFile while the search runs (removed when it ends).
inline constexpr const char* kGainSearchPartialFile = "gain_search.partial.json";

/// The optimal integrator gain for `run`, recorded in `record` (kGainSearchFile: the gain, its RMS, every gain tried,
/// and what the search ran on: the scenario, the bench's prefix and COG keywords ("" and none for the simulator),
/// seconds per gain, seed). Searched on the bench itself (control::tune_integrator_on, tune_seconds_for() of frames per
/// gain, RMS of the measured COG), else in the simulator (control::tune_integrator). A record `earlier` ("" for none)
/// of the same search, with the same inputs, is read instead of searching again: a resumed training keeps the
/// reference integrator it started with, and `aorl evaluate` takes its policy's training's search when it would run
/// the same one (on a bench a search takes 28 runs of real time, and its result is noisy). On a bench every run is
/// added to kGainSearchPartialFile beside `record` as it ends, and the same search started again reuses those runs
/// (an interrupted search loses at most the run it was in). Prints which it did and, for a record of another search,
/// which inputs differ.
control::GainSearch recorded_gain_search(const RunEnvironment& run, const config::Scenario& scenario,
                                         double tune_seconds, std::uint64_t seed, const std::filesystem::path& record,
                                         const std::filesystem::path& earlier);

/// summary.json's "bench" object: the bench's fault counters, its stream prefix and whether it reports its truth.
nlohmann::json bench_summary(const lab::BenchEnvironment& bench, const std::string& prefix);

/// --no-report, for the commands that render their run folder's figures when they end.
void add_no_report_option(CLI::App& app, bool& no_report);

/// Renders `dir`'s figures and index.html as `aorl report DIR` does and prints where they are. A failure (e.g. no
/// gnuplot) is printed as a warning: the run's own files are written by then and stay valid.
void render_report(const std::filesystem::path& dir);

/// What StopSignals prints for a training run.
inline constexpr const char* kStopMessage =
    "\naorl: stopping after this episode, with a checkpoint (press Ctrl-C again to quit without one)\n";

/// SIGINT / SIGTERM while a long run (a training) goes on: the first one prints `message` and asks the run to stop
/// at its next checkpoint (requested() turns true); the handlers then revert to the default, so that a second one
/// ends the process at once. The default handlers are back when this is destroyed.
class StopSignals {
 public:
  explicit StopSignals(const char* message);
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  /// Whether a signal asked the run to stop.
  static bool requested();
  /// The signal that did (0 for none).
  static int signal_number();
};

}  // namespace aorl::cli
