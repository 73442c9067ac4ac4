#include "common.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <vector>

#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/io/files.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "aorl/report/report.hpp"

namespace aorl::cli {

void ScenarioOptions::add_to(CLI::App& app) {
  app.add_option("--scenario", scenario, "Preset name (" + fmt::format("{}", fmt::join(config::preset_names(), ", ")) +
                                             ") or a TOML scenario file")
      ->capture_default_str();
  app.add_option("--set", overrides, "Override a scenario key, e.g. --set loop.lag_frames=2 (repeatable)");
}

config::Scenario ScenarioOptions::load() const { return config::load_scenario(scenario, overrides); }

std::filesystem::path prepare_output(const std::string& out, const config::Scenario& scenario) {
  const std::filesystem::path dir(out);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) fail("{}: cannot create the output folder: {}", dir.string(), ec.message());
  std::ofstream file(dir / "scenario.toml");
  if (!file) fail("{}: cannot write", (dir / "scenario.toml").string());
  file << "# Fully resolved scenario; load it with --scenario " << (dir / "scenario.toml").string() << "\n"
       << config::to_toml(scenario) << "\n";
  return dir;
}

void claim_run_folder(const std::filesystem::path& dir, const std::string& command, bool overwrite) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(dir, ec)) {
    const fs::path marker = dir / kRunMarkerFile;
    std::string owner;
    if (std::ifstream in(marker); in) std::getline(in, owner);
    const bool unmarked_run =
        owner.empty() && (fs::exists(dir / "summary.json", ec) || fs::exists(dir / "scenario.toml", ec));
    if ((!owner.empty() && owner != command) || unmarked_run) {
      const std::string what = owner.empty() ? std::string("another run") : fmt::format("a run of `aorl {}`", owner);
      if (!overwrite) {
        fail("--out {}: the folder holds {}; give another --out, or --overwrite to replace it", dir.string(), what);
      }
      for (const auto& entry : fs::directory_iterator(dir)) fs::remove_all(entry.path());
    }
  }
  fs::create_directories(dir, ec);
  if (ec) fail("{}: cannot create the output folder: {}", dir.string(), ec.message());
  std::ofstream out(dir / kRunMarkerFile, std::ios::trunc);
  out << command << "\n";
  if (!out) fail("{}: cannot write", (dir / kRunMarkerFile).string());
}

std::filesystem::path prepare_output(const std::string& out, const config::Scenario& scenario,
                                     const std::string& command, bool overwrite) {
  claim_run_folder(out, command, overwrite);
  return prepare_output(out, scenario);
}

void add_overwrite_option(CLI::App& app, bool& overwrite) {
  app.add_flag("--overwrite", overwrite,
               "Replace a run of another subcommand in the --out folder (its files are removed first)");
}

void write_telemetry(const std::filesystem::path& dir, const std::string& stem, const control::Telemetry& t) {
  const auto n = static_cast<Eigen::Index>(t.frames());
  Eigen::MatrixXd table(n, 12);
  for (Eigen::Index k = 0; k < n; ++k) table(k, 0) = static_cast<double>(k) / t.rate_hz;
  table.middleCols(1, 2) = t.disturbance;
  table.middleCols(3, 2) = t.residual;
  table.middleCols(5, 2) = t.observation;
  table.middleCols(7, 2) = t.command;
  table.middleCols(9, 2) = t.correction;
  table.col(11) = t.reward;
  const std::vector<std::string> columns{"t_s",   "dist_x", "dist_y", "res_x", "res_y", "obs_x",
                                         "obs_y", "cmd_x",  "cmd_y",  "dm_x",  "dm_y",  "reward"};
  io::write_csv(dir / (stem + ".csv"), columns, table);
  io::write_fits_table(dir / (stem + ".fits"), columns, table);
}

void write_residual_psd(const std::filesystem::path& dir, const std::string& stem, const control::Telemetry& t) {
  const int segment = static_cast<int>(std::min<std::size_t>(t.frames(), 1024));
  const stats::Psd psd = stats::welch_psd(t.residual, t.rate_hz, segment);
  Eigen::MatrixXd table(psd.frequency_hz.size(), 1 + psd.power.cols());
  table.col(0) = psd.frequency_hz;
  table.rightCols(psd.power.cols()) = psd.power;
  io::write_csv(dir / (stem + ".csv"), {"frequency_hz", "psd_x", "psd_y"}, table);
}

nlohmann::json rms_json(const Eigen::Ref<const Eigen::MatrixXd>& residual) {
  const stats::Rms r = stats::rms(residual);
  return {{"rms", r.total}, {"rms_x", r.per_axis[0]}, {"rms_y", r.per_axis[1]}};
}

bool show_progress() { return isatty(STDERR_FILENO) != 0; }

void progress_line(const std::string& text) {
  if (!show_progress()) return;
  std::fprintf(stderr, "\r\033[K%s", text.c_str());
  std::fflush(stderr);
}

void progress_done() {
  if (show_progress()) std::fprintf(stderr, "\n");
}

std::size_t frames_for(const config::Scenario& scenario, double seconds) {
  if (!(seconds > 0.0)) fail("--seconds = {} must be positive", seconds);
  // Every frame's telemetry is kept in memory (about 100 bytes a frame) and written at the end.
  constexpr double kMaxFrames = 5e7;
  const double frames = seconds * scenario.loop.rate_hz;
  if (!(frames <= kMaxFrames)) {
    fail("--seconds = {} is {:.3g} frames at {} Hz (loop.rate_hz); a run holds at most {:.0f} frames ({:.0f} s at this "
         "rate, about 5 GB of telemetry): run it in parts",
         seconds, frames, scenario.loop.rate_hz, kMaxFrames, kMaxFrames / scenario.loop.rate_hz);
  }
  return std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(frames)));
}

void add_bench_option(CLI::App& app, std::string& prefix) {
  app.add_option("--bench", prefix,
                 "Run on a lab bench (or `aorl bench-emulator`) through ImageStreamIO streams with this prefix, "
                 "stream names from [bench] (docs/lab.md)");
}

RunEnvironment open_environment(const config::Scenario& scenario, const std::string& bench_prefix,
                                const std::filesystem::path& out_dir) {
  RunEnvironment run;
  if (bench_prefix.empty()) {
    // The simulator does not fly the [bench] table, but a mistyped bench key is an error wherever the scenario runs.
    static_cast<void>(lab::parse_bench_params(scenario));
    run.env = std::make_unique<loop::TipTiltEnvironment>(scenario);
  } else {
    auto bench = lab::open_bench_for_run(scenario, bench_prefix, out_dir);
    run.bench = bench.get();
    run.env = std::move(bench);
  }
  return run;
}

void add_tune_seconds_option(CLI::App& app, double& seconds, const std::string& help) {
  app.add_option("--tune-seconds", seconds,
                 help + ", s (default: 1 s or 500 frames, whichever is longer; in the simulator at least 20 draws of a "
                        "varying vibration)")
      ->check(CLI::NonNegativeNumber);
}

// Draws of a varying vibration the simulator's default gain search covers, and below which a search is warned of.
constexpr int kGainSearchDraws = 20;

double tune_seconds_for(const config::Scenario& scenario, double requested, bool on_bench) {
  if (requested > 0.0) return requested;
  const double seconds = std::max(1.0, 500.0 / scenario.loop.rate_hz);
  const auto& varying = scenario.disturbance.varying_vibration;
  if (!varying || on_bench) return seconds;
  return std::max(seconds, double{kGainSearchDraws} * varying->redraw_every / scenario.loop.rate_hz);
}

void add_id_seconds_option(CLI::App& app, double& seconds) {
  app.add_option("--id-seconds", seconds,
                 "Identification run of LQG and the predictive controller, s (default: the longest of 20 s, 8192 "
                 "frames and 60 frames per frame of --history or of the longest --averages)")
      ->check(CLI::NonNegativeNumber);
}

void add_predictive_startup_option(CLI::App& app, bool& startup) {
  app.add_flag("--startup", startup,
               "Predictive controller: while fewer than --history frames have been seen since the episode start, "
               "predict from predictors fitted on 1, 2, 4, ... frames (default: the missing frames read as the mean, "
               "a transient of about --history frames)");
}

void add_predictive_averages_option(CLI::App& app, std::vector<double>& average_frames) {
  app.add_option("--averages", average_frames,
                 "Predictive controller: time constants (frames, >= 1) of exponential averages of the whole past used "
                 "beside the --history past values, e.g. --averages 10,20,50,100,200,500,1000 (default: none)")
      ->delimiter(',')
      ->check(CLI::Range(1.0, 1e9));
}

control::PredictorOptions predictor_options(int history, bool startup, std::vector<double> averages) {
  control::PredictorOptions options;
  options.history_frames = history;
  options.startup = startup;
  options.average_frames = std::move(averages);
  if (!options.average_frames.empty()) options.regularization = control::kAveragesRegularization;
  return options;
}

std::int64_t memory_frames(const control::PredictorOptions& options) {
  double longest = options.history_frames;
  for (const double tau : options.average_frames) longest = std::max(longest, tau);
  return static_cast<std::int64_t>(std::ceil(longest));
}

double id_seconds_for(const config::Scenario& scenario, double requested, std::int64_t history_frames) {
  if (requested > 0.0) return requested;
  constexpr double kFramesPerCoefficient = 60.0;
  const double frames = std::max(8192.0, kFramesPerCoefficient * static_cast<double>(history_frames));
  return std::max(20.0, frames / scenario.loop.rate_hz);
}

std::uint64_t id_seed_for(std::uint64_t seed, std::int64_t requested) {
  return requested >= 0 ? static_cast<std::uint64_t>(requested) : seed + 1000;
}

void warn_if_few_draws(const config::Scenario& scenario, std::size_t frames, const char* remedy) {
  const auto& varying = scenario.disturbance.varying_vibration;
  if (!varying || frames >= kGainSearchDraws * static_cast<std::size_t>(varying->redraw_every)) return;
  const std::size_t every = static_cast<std::size_t>(varying->redraw_every);
  std::fprintf(stderr,
               "warning: each run of the gain search is %zu frames, %zu draw(s) of the varying vibration (redrawn "
               "every %zu frames), so the gain is tuned to those draws; %s\n",
               frames, (frames + every - 1) / every, every, remedy);
}

namespace {

// A search's RMS values in JSON, where an unstable gain's infinite RMS is null.
std::vector<double> rms_values_from(const nlohmann::json& values) {
  std::vector<double> out;
  for (const nlohmann::json& v : values) {
    out.push_back(v.is_null() ? std::numeric_limits<double>::infinity() : v.get<double>());
  }
  return out;
}

// The runs of an interrupted search recorded in `file` (kGainSearchPartialFile), if it was a search of `inputs`; none
// otherwise, and what was found is said.
control::GainSearch interrupted_runs(const std::filesystem::path& file, const nlohmann::json& inputs) {
  control::GainSearch done;
  try {
    std::ifstream in(file);
    const nlohmann::json found = nlohmann::json::parse(in);
    if (found.at("inputs") != inputs) {
      std::printf("%s is of another search: its runs are not reused\n", file.string().c_str());
      return {};
    }
    done.gains = found.at("gains").get<std::vector<double>>();
    done.rms_values = rms_values_from(found.at("rms_values"));
    if (done.gains.size() != done.rms_values.size()) throw std::runtime_error("as many gains as RMS values expected");
  } catch (const std::exception& e) {
    std::printf("%s unreadable (%s): its runs are not reused\n", file.string().c_str(), e.what());
    return {};
  }
  std::printf("reusing the %zu runs of an interrupted gain search recorded in %s\n", done.gains.size(),
              file.string().c_str());
  return done;
}

// SIGINT / SIGTERM during a bench's gain search: the message (written before the handler is set) says where the runs
// made are kept, then the signal ends the process as it would have.
char g_search_stop_message[1024];
std::size_t g_search_stop_message_size = 0;

extern "C" void on_signal_during_search(int signal) {
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, g_search_stop_message, g_search_stop_message_size);
  std::signal(signal, SIG_DFL);
  std::raise(signal);
}

// Sets on_signal_during_search() for SIGINT and SIGTERM while it lives, and puts the handlers before back after.
class SearchStopMessage {
 public:
  explicit SearchStopMessage(const std::filesystem::path& partial) {
    const int n = std::snprintf(g_search_stop_message, sizeof g_search_stop_message,
                                "\naorl: gain search interrupted; each run made so far is kept in %s, and the same "
                                "command goes on from there\n",
                                partial.string().c_str());
    g_search_stop_message_size = std::min(sizeof g_search_stop_message - 1, static_cast<std::size_t>(std::max(n, 0)));
    before_int_ = std::signal(SIGINT, on_signal_during_search);
    before_term_ = std::signal(SIGTERM, on_signal_during_search);
  }
  ~SearchStopMessage() {
    std::signal(SIGINT, before_int_);
    std::signal(SIGTERM, before_term_);
  }
  SearchStopMessage(const SearchStopMessage&) = delete;
  SearchStopMessage& operator=(const SearchStopMessage&) = delete;

 private:
  void (*before_int_)(int) = SIG_DFL;
  void (*before_term_)(int) = SIG_DFL;
};

// The search on `run` (see recorded_gain_search). On a bench, every run made is added to `partial` (with the runs of
// `done`, reused) as it ends, and a signal that ends the search says so.
control::GainSearch tune_gain(const RunEnvironment& run, const config::Scenario& scenario, double tune_seconds,
                              std::uint64_t seed, const nlohmann::json& inputs, const control::GainSearch& done,
                              const std::filesystem::path& partial) {
  const double seconds = tune_seconds_for(scenario, tune_seconds, run.bench != nullptr);
  const std::size_t frames = frames_for(scenario, seconds);
  warn_if_few_draws(scenario, frames, "give a longer --tune-seconds, or --gain G");
  if (!run.bench) return control::tune_integrator(scenario, seconds, seed);
  // On a bench each run takes `seconds` of real time (less for an emulator in lockstep): the progress line counts the
  // runs and extrapolates the time left from those made now.
  const SearchStopMessage stop_message(partial);
  const auto started = std::chrono::steady_clock::now();
  control::GainSearch measured = done;
  std::size_t made = 0;
  const auto on_run = [&](std::size_t k, std::size_t runs, double gain, double rms) {
    measured.gains.push_back(gain);
    measured.rms_values.push_back(rms);
    io::write_json(partial, {{"gains", measured.gains},
                                   {"rms_values", measured.rms_values},
                                   {"inputs", inputs},
                                   {"units", {{"rms", "lambda/D"}, {"seconds_per_gain", "s"}}}});
    ++made;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    const std::string text =
        fmt::format("tuning the integrator gain on the bench: run {} of {} (g = {:.3f}: {:.4f} lambda/D), about {:.0f} "
                    "s left",
                    k, runs, gain, rms, elapsed / static_cast<double>(made) * static_cast<double>(runs - k));
    // On a terminal one line that updates; in a log (no terminal) a line per run, minutes apart on a real bench.
    if (show_progress()) {
      progress_line(text);
    } else {
      std::fprintf(stderr, "%s\n", text.c_str());
    }
  };
  return control::tune_integrator_on(*run.env, frames, seed, done, on_run);
}

}  // namespace

control::GainSearch recorded_gain_search(const RunEnvironment& run, const config::Scenario& scenario,
                                         double tune_seconds, std::uint64_t seed, const std::filesystem::path& record,
                                         const std::filesystem::path& earlier) {
  // A bench is named by its prefix and described by its COG keywords (an emulator's delay and SLM).
  nlohmann::json bench_keywords = nlohmann::json::array();
  if (run.bench) {
    for (const lab::StreamKeyword& k : run.bench->bench_keywords()) {
      bench_keywords.push_back(k.name + " = " + lab::keyword_value_text(k));
    }
  }
  const nlohmann::json inputs{{"scenario", config::to_toml(scenario)},
                              {"bench", run.bench ? run.bench->prefix() : std::string{}},
                              {"bench_keywords", bench_keywords},
                              {"seconds_per_gain", tune_seconds_for(scenario, tune_seconds, run.bench != nullptr)},
                              {"seed", seed}};
  const auto write_record = [&record](const nlohmann::json& content) {
    std::ofstream out(record);
    if (!out) fail("{}: cannot write", record.string());
    out << content.dump(1) << "\n";
  };
  if (!earlier.empty() && std::filesystem::exists(earlier)) {
    try {
      std::ifstream in(earlier);
      const nlohmann::json found = nlohmann::json::parse(in);
      const nlohmann::json& found_inputs = found.at("inputs");
      if (found_inputs == inputs) {
        control::GainSearch search;
        search.gain = found.at("gain").get<double>();
        search.rms = found.at("rms").get<double>();
        search.gains = found.at("gains").get<std::vector<double>>();
        search.rms_values = rms_values_from(found.at("rms_values"));
        std::printf("integrator gain %.3f from %s (the same search, recorded)\n", search.gain,
                    earlier.string().c_str());
        if (record != earlier) write_record(found);
        return search;
      }
      std::string differ;
      for (const auto& [key, value] : inputs.items()) {
        if (!found_inputs.contains(key) || found_inputs.at(key) != value) differ += (differ.empty() ? "" : ", ") + key;
      }
      std::printf("%s is of another search (inputs that differ: %s): searching again\n", earlier.string().c_str(),
                  differ.c_str());
    } catch (const std::exception& e) {
      std::printf("%s unreadable (%s): searching again\n", earlier.string().c_str(), e.what());
    }
  }
  // On a bench the search is minutes of real time: its runs are recorded as they end, and the same search started
  // again after an interruption goes on from there.
  const std::filesystem::path partial = record.parent_path() / kGainSearchPartialFile;
  const control::GainSearch done =
      run.bench && std::filesystem::exists(partial) ? interrupted_runs(partial, inputs) : control::GainSearch{};
  progress_line("tuning the integrator gain...");
  const control::GainSearch search = tune_gain(run, scenario, tune_seconds, seed, inputs, done, partial);
  progress_done();
  write_record({{"gain", search.gain},
                {"rms", search.rms},
                {"gains", search.gains},
                {"rms_values", search.rms_values},
                {"inputs", inputs},
                {"units", {{"rms", "lambda/D"}, {"seconds_per_gain", "s"}}}});
  std::error_code ignored;
  std::filesystem::remove(partial, ignored);
  return search;
}

nlohmann::json bench_summary(const lab::BenchEnvironment& bench, const std::string& prefix) {
  nlohmann::json j = lab::faults_json(bench.faults());
  j["prefix"] = prefix;
  j["truth"] = bench.has_truth();
  return j;
}

void add_no_report_option(CLI::App& app, bool& no_report) {
  app.add_flag("--no-report", no_report, "Do not render the figures and index.html at the end (`aorl report DIR`)");
}

void render_report(const std::filesystem::path& dir) {
  try {
    const report::Report r = report::render(dir);
    if (!r.index.empty()) std::printf("report: %s (%zu figures)\n", r.index.string().c_str(), r.figures.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "warning: no report for %s: %s\n", dir.string().c_str(), e.what());
  }
}

namespace {

volatile std::sig_atomic_t g_stop_signal = 0;
const char* g_stop_message = "";
std::size_t g_stop_message_size = 0;

extern "C" void on_stop_signal(int signal) {
  g_stop_signal = signal;
  std::signal(signal, SIG_DFL);
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, g_stop_message, g_stop_message_size);
}

}  // namespace

StopSignals::StopSignals(const char* message) {
  g_stop_message = message;
  g_stop_message_size = std::strlen(message);
  g_stop_signal = 0;
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}

StopSignals::~StopSignals() {
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}

bool StopSignals::requested() { return g_stop_signal != 0; }

int StopSignals::signal_number() { return static_cast<int>(g_stop_signal); }

}  // namespace aorl::cli
