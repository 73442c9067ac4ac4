#include "highorder.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "aorl/analysis/highorder_run.hpp"
#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/loop/highorder_env.hpp"
#include "common.hpp"

namespace aorl::cli {
namespace {

// The key of a baseline in summary.json, file and folder names: none -> open_loop, modal-gains -> modal_gains.
std::string key_of(const std::string& name) {
  if (name == "none") return "open_loop";
  std::string key = name;
  for (char& c : key) c = c == '-' ? '_' : c;
  return key;
}

// What a baseline was built with, for summary.json.
nlohmann::json baseline_json(const std::string& name, const control::ModalBaselines& baselines) {
  const control::ModalBaselineOptions& o = baselines.options();
  const nlohmann::json fit{{"seed", o.fit_seed},
                           {"frames", o.fit_frames},
                           {"gain", o.gain},
                           {"leak", o.leak},
                           {"weak_leak", o.weak_leak}};
  nlohmann::json j{{"controller", name}, {"modal_threshold", o.threshold}, {"slave_below", o.slave_below}};
  if (name == "integrator") {
    j["gain"] = o.gain;
    j["leak"] = o.leak;
    j["weak_mode"] = o.weak_mode;
    j["weak_leak"] = o.weak_leak;
  } else if (name == "modal-gains") {
    const Eigen::VectorXd& g = baselines.modal_gains();
    j["leak"] = o.leak;
    j["weak_mode"] = o.weak_mode;
    j["weak_leak"] = o.weak_leak;
    j["max_modal_gain"] = o.max_modal_gain;
    j["gain_min"] = g.minCoeff();
    j["gain_mean"] = g.mean();
    j["gain_max"] = g.maxCoeff();
    j["fit"] = fit;
  } else if (name == "predictive") {
    j["history_frames"] = o.history_frames;
    j["ridge"] = o.ridge;
    j["fit"] = fit;
  }
  return j;
}

// One controller's run: the run, and summary.json's object (the measured fields and the controller's settings).
struct Measured {
  analysis::HighOrderRun run;
  nlohmann::json json;
};

Measured measure(loop::HighOrderEnvironment& env, control::ModalBaselines& baselines, const std::string& name,
                 std::uint64_t seed, std::size_t frames, std::size_t settle) {
  if (name != "none" && name != "integrator") progress_line(fmt::format("{}: fitting...", name));
  const auto controller = baselines.make(name);
  Measured m;
  m.run = analysis::run_highorder(env, *controller, baselines.basis(), seed, frames, settle, [&](std::size_t k) {
    progress_line(fmt::format("{}: {}/{} frames", name, k, frames));
  });
  progress_done();
  m.json = analysis::highorder_summary(m.run);
  m.json.update(baseline_json(name, baselines));
  return m;
}

// The scenario run for `frames`: one episode long enough for the run and for the fits' record.
config::Scenario run_scenario(const config::Scenario& scenario, std::size_t frames,
                              const control::ModalBaselineOptions& options) {
  config::Scenario run = scenario;
  run.loop.episode_length = static_cast<int>(std::max(frames, options.fit_frames));
  return run;
}

}  // namespace

control::ModalBaselineOptions highorder_options(const CLI::App& cmd, const config::Scenario& scenario,
                                                std::uint64_t id_seed) {
  for (const char* name : {"--bench", "--policy", "--averages", "--startup", "--tune-seconds", "--turbulence-order"}) {
    const CLI::Option* option = cmd.get_option_no_throw(name);
    if (option && option->count() > 0) {
      fail("{} does not apply to the high-order loop (scenario '{}'; docs/highorder.md, \"Runs\")", name,
           scenario.name);
    }
  }
  // A value from the command line, when it was given.
  const auto given = [&cmd](const char* name) {
    const CLI::Option* option = cmd.get_option_no_throw(name);
    return option && option->count() > 0 ? option : nullptr;
  };
  control::ModalBaselineOptions options;
  if (const auto* o = given("--gain")) options.gain = o->as<double>();
  if (const auto* o = given("--leak")) options.leak = o->as<double>();
  if (const auto* o = given("--history")) options.history_frames = o->as<int>();
  if (const auto* o = given("--regularization")) options.ridge = o->as<double>();
  if (const auto* o = given("--id-seconds"); o && o->as<double>() > 0.0) {
    options.fit_frames = frames_for(scenario, o->as<double>());
  }
  options.fit_seed = id_seed;
  return options;
}

void simulate_highorder(const config::Scenario& scenario, const std::string& controller,
                        const control::ModalBaselineOptions& options, double seconds, std::uint64_t seed,
                        const std::filesystem::path& dir) {
  const std::size_t frames = frames_for(scenario, seconds);
  loop::HighOrderEnvironment env(run_scenario(scenario, frames, options));
  control::ModalBaselines baselines(env, options);
  const Measured m = measure(env, baselines, controller, seed, frames,
                             analysis::highorder_settle_frames(frames, scenario.loop.rate_hz));
  analysis::write_highorder_run(dir, m.run);
  nlohmann::json summary = m.json;
  summary["scenario"] = scenario.name;
  summary["seed"] = seed;
  summary["seconds"] = seconds;
  io::write_json(dir / "summary.json", summary);
  std::printf("%s on %s: residual %.1f nm, Strehl %.3f, contrast %.2e / %.2e / %.2e / %.2e at 2/3/5/8 lambda/D -> %s\n",
              controller.c_str(), scenario.name.c_str(), m.run.residual_rms_nm, m.run.strehl, m.run.contrast[1],
              m.run.contrast[2], m.run.contrast[4], m.run.contrast[7], dir.string().c_str());
}

void compare_highorder(const config::Scenario& scenario, const control::ModalBaselineOptions& options, double seconds,
                       double settle_seconds, std::uint64_t seed, const std::filesystem::path& dir) {
  const std::size_t frames = frames_for(scenario, seconds);
  const std::size_t settle = settle_seconds >= 0.0
                                 ? static_cast<std::size_t>(std::llround(settle_seconds * scenario.loop.rate_hz))
                                 : analysis::highorder_settle_frames(frames, scenario.loop.rate_hz);
  if (settle >= frames) fail("--settle-seconds = {} must be shorter than --seconds = {}", settle_seconds, seconds);
  loop::HighOrderEnvironment env(run_scenario(scenario, frames, options));
  control::ModalBaselines baselines(env, options);

  // evaluate: the same realization (seed) for every controller; each one's files in its own folder.
  nlohmann::json summary{
      {"scenario", scenario.name}, {"seed", seed},
      {"seconds", seconds},        {"frames", frames},
      {"settle_frames", settle},   {"fit", {{"seed", options.fit_seed}, {"frames", options.fit_frames}}}};
  std::vector<std::string> columns{"separation_lambda_d"};
  Eigen::MatrixXd curves;
  std::string table =
      "| controller | residual RMS (nm) | Strehl | contrast 2 λ/D | 3 λ/D | 5 λ/D | 8 λ/D |\n"
      "|---|---|---|---|---|---|---|\n";
  std::printf("%s, %.1f s, seed %llu (fitted on seed %llu), after %zu settling frames:\n", scenario.name.c_str(),
              seconds, static_cast<unsigned long long>(seed), static_cast<unsigned long long>(options.fit_seed),
              settle);
  std::printf("  %-12s %12s %7s %9s %9s %9s %9s\n", "controller", "residual nm", "Strehl", "C(2)", "C(3)", "C(5)",
              "C(8)");
  for (const std::string& name : control::kModalBaselineNames) {
    const std::string key = key_of(name);
    Measured m = measure(env, baselines, name, seed, frames, settle);
    analysis::write_highorder_run(dir / key, m.run);
    io::write_json(dir / key / "summary.json", m.json);
    if (curves.size() == 0) {
      curves.resize(m.run.contrast.size(), static_cast<Eigen::Index>(control::kModalBaselineNames.size()) + 1);
      curves.col(0) = m.run.separation_lambda_d;
    }
    curves.col(static_cast<Eigen::Index>(columns.size())) = m.run.contrast;
    columns.push_back(key);
    const nlohmann::json& c = m.json["contrast"];
    const auto at = [&c](const char* k) { return c[k].get<double>(); };
    table += fmt::format("| {} | {:.1f} | {:.3f} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |\n", key, m.run.residual_rms_nm,
                         m.run.strehl, at("2"), at("3"), at("5"), at("8"));
    std::printf("  %-12s %12.1f %7.3f %9.2e %9.2e %9.2e %9.2e\n", key.c_str(), m.run.residual_rms_nm, m.run.strehl,
                at("2"), at("3"), at("5"), at("8"));
    summary["units"] = m.json["units"];  // the same for every row
    m.json.erase("units");
    summary[key] = m.json;
  }
  io::write_csv(dir / "contrast.csv", columns, curves);
  io::write_json(dir / "summary.json", summary);
  std::ofstream md(dir / "table.md");
  if (!md) fail("{}: cannot write", (dir / "table.md").string());
  md << table;
  std::printf("-> %s\n", dir.string().c_str());
}

}  // namespace aorl::cli
