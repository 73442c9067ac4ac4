// aorl compare: open loop, the optimal integrator, LQG, predictive control, an RL policy and the bound on one scenario,
// every controller on the same disturbance realization, as one table and the figures of `aorl report`.
//
// Honesty of the comparison: the integrator's gain is tuned, and the LQG model and the predictor are fitted, on an
// identification run with another seed (--id-seed, default seed + 1000) than the evaluation (--seed). The bound is the
// stationary one of `aorl bound` (no fitting at all).

#include <algorithm>
#include <cstdio>
#include <fstream>

#include "aorl/analysis/bound.hpp"
#include "aorl/control/identification.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/lqg.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/io/files.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"
#include "highorder.hpp"
// The RL row needs the policy loader of the runtime module.
#if defined(AORL_RL_COMMANDS) && __has_include("rl_controller.hpp")
#define AORL_COMPARE_RL 1
#include "rl_controller.hpp"
#endif

namespace aorl::cli {
namespace {

/// One row of the comparison.
struct Row {
  std::string key;      // summary.json key
  std::string label;    // table and legend
  nlohmann::json json;  // rms fields and details
  Eigen::MatrixXd psd;  // residual PSD, columns x and y, (lambda/D)^2/Hz
};

}  // namespace

void add_compare(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    double seconds = 10.0;
    double tune_seconds = 0.0;  // 0: tune_seconds_for()
    double id_seconds = 0.0;  // 0: id_seconds_for()
    double settle_seconds = -1.0;
    std::uint64_t seed = 1;
    std::int64_t id_seed = -1;
    int history = 64;
    std::vector<double> averages;
    bool startup = false;
    double regularization = 1e-6;
    int turbulence_order = 2;
    std::string policy;
    std::string runtime = "torch";
    bool no_report = false;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "compare",
      "Open loop, optimal integrator, LQG, predictive, RL and the bound on one realization: table and figures");
  options->scenario.add_to(*cmd);
  cmd->add_option("--seconds", options->seconds, "Evaluation duration, s (one episode)")->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the evaluation realization")
      ->check(kSeedCheck)->capture_default_str();
  add_id_seconds_option(*cmd, options->id_seconds);
  cmd->add_option("--id-seed", options->id_seed,
                  "Seed of the identification run and of the integrator's gain search (default: seed + 1000)");
  add_tune_seconds_option(*cmd, options->tune_seconds, "Duration of each run of the integrator's gain search");
  cmd->add_option("--history", options->history, "Past frames used by the predictive controller")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  add_predictive_startup_option(*cmd, options->startup);
  add_predictive_averages_option(*cmd, options->averages);
  CLI::Option* regularization = cmd->add_option(
      "--regularization", options->regularization,
      "Ridge regularisation of the predictor (relative; default 1e-6, with --averages 1e-9)");
  regularization->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--turbulence-order", options->turbulence_order, "AR order of the LQG background model (1 or 2)")
      ->check(CLI::Range(1, 2))
      ->capture_default_str();
  cmd->add_option("--settle-seconds", options->settle_seconds,
                  "The rms_settled column leaves out this start of the run, s (default: 1 s, or a tenth of a shorter "
                  "run)");
#ifdef AORL_COMPARE_RL
  cmd->add_option("--policy", options->policy, "Policy folder written by `aorl train` (DIR/policy): adds the rl row");
  cmd->add_option("--runtime", options->runtime, kRuntimeHelp)
      ->check(CLI::IsMember({"torch", "rt"}))
      ->capture_default_str();
#endif
  add_no_report_option(*cmd, options->no_report);
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options, regularization, cmd] {
    const config::Scenario scenario = options->scenario.load();
    if (scenario.telescope) {  // a high-order scenario: its modal baselines (highorder.hpp)
      const std::uint64_t id_seed = id_seed_for(options->seed, options->id_seed);
      if (id_seed == options->seed) fail("--id-seed must differ from --seed: controllers are not fitted to the test");
      const control::ModalBaselineOptions modal = highorder_options(*cmd, scenario, id_seed);
      const std::filesystem::path dir = prepare_output(options->out, scenario, "compare", options->overwrite);
      compare_highorder(scenario, modal, options->seconds, options->settle_seconds, options->seed, dir);
      if (!options->no_report) render_report(dir);
      return;
    }
    const std::size_t frames = frames_for(scenario, options->seconds);
    const double settle_seconds =
        options->settle_seconds >= 0.0 ? options->settle_seconds : std::min(1.0, 0.1 * options->seconds);
    const auto settle = static_cast<Eigen::Index>(std::llround(settle_seconds * scenario.loop.rate_hz));
    if (settle >= static_cast<Eigen::Index>(frames)) {
      fail("--settle-seconds = {} must be shorter than --seconds = {}", settle_seconds, options->seconds);
    }
    const std::uint64_t id_seed = id_seed_for(options->seed, options->id_seed);
    if (id_seed == options->seed) fail("--id-seed must differ from --seed: controllers are not fitted to the test");
    const int lag = scenario.loop.lag_frames;
    config::Scenario run = scenario;
    run.loop.episode_length = static_cast<int>(frames);
    loop::TipTiltEnvironment env(run);
#ifdef AORL_COMPARE_RL
    RlController rl;
    if (!options->policy.empty()) rl = load_rl_controller(options->policy, options->runtime, env);
#endif
    const std::filesystem::path dir = prepare_output(options->out, scenario, "compare", options->overwrite);

    // fit: every controller's parameters from the identification seed.
    progress_line("tuning the integrator gain...");
    const control::GainSearch search =
        control::tune_integrator(scenario, tune_seconds_for(scenario, options->tune_seconds, false), id_seed);
    progress_line("identification run...");
    control::PredictorOptions predictor_options =
        cli::predictor_options(options->history, options->startup, options->averages);
    if (regularization->count() > 0) predictor_options.regularization = options->regularization;
    const double id_seconds = id_seconds_for(scenario, options->id_seconds, memory_frames(predictor_options));
    const control::Telemetry id = control::identification_run(scenario, id_seconds, id_seed, search.gain);
    const Eigen::MatrixXd pol = control::pseudo_open_loop(id);
    control::IdentificationOptions id_options;
    id_options.turbulence_order = options->turbulence_order;
    const control::DisturbanceModel model = control::identify_disturbance(pol, scenario.loop.rate_hz, id_options);
    const std::vector<control::LinearPredictor> predictors =
        control::fit_predictors(pol, lag, predictor_options);
    progress_done();
    io::write_json(dir / "lqg_model.json", model.to_json());
    Eigen::MatrixXd coefficients(options->history, static_cast<Eigen::Index>(predictors.size()) + 1);
    for (int k = 0; k < options->history; ++k) coefficients(k, 0) = k;
    for (std::size_t a = 0; a < predictors.size(); ++a) {
      coefficients.col(static_cast<Eigen::Index>(a) + 1) = predictors[a].coefficients.head(options->history);
    }
    io::write_csv(dir / "predictor.csv", {"lag_k", "w_x", "w_y"}, coefficients);

    // evaluate: the same realization (seed) for every controller.
    control::OpenLoop open_loop;
    control::Integrator integrator(search.gain);
    control::Lqg lqg(model, lag);
    control::PredictiveController predictive(predictors, lag);
    struct Entry {
      const char* key;
      std::string label;
      control::Controller* controller;
    };
    const std::string predictive_label =
        fmt::format("predictive n={}{}", options->history,
                    options->averages.empty() ? std::string() : fmt::format("+{}av", options->averages.size()));
    std::vector<Entry> entries{{"open_loop", "open loop", &open_loop},
                               {"integrator", fmt::format("integrator g={:.3f}", search.gain), &integrator},
                               {"lqg", "LQG", &lqg},
                               {"predictive", predictive_label, &predictive}};
#ifdef AORL_COMPARE_RL
    if (rl.controller) entries.push_back({"rl", "RL", rl.controller.get()});
#endif
    const int segment = static_cast<int>(std::min<std::size_t>(frames, 1024));
    std::vector<Row> rows;
    Eigen::VectorXd frequency;
    for (const Entry& e : entries) {
      const control::Telemetry t = control::run_closed_loop(env, *e.controller, options->seed, frames, [&](std::size_t k) {
        progress_line(fmt::format("compare {}: {}/{} frames", e.key, k, frames));
      });
      progress_done();
      Row row{e.key, e.label, rms_json(t.residual), {}};
      row.json["rms_settled"] = stats::rms(t.residual.bottomRows(t.residual.rows() - settle)).total;
      row.json["runaway_frames"] = t.runaway_frames;
      const stats::Psd psd = stats::welch_psd(t.residual, t.rate_hz, segment);
      frequency = psd.frequency_hz;
      row.psd = psd.power;
      write_telemetry(dir, std::string("telemetry_") + e.key, t);
      rows.push_back(std::move(row));
    }
    rows[1].json["gain"] = search.gain;
    nlohmann::json modes = nlohmann::json::array();
    for (const auto& axis : model.axes) modes.push_back(axis.vibrations.size());
    rows[2].json["vibration_modes_per_axis"] = modes;
    rows[2].json["turbulence_order"] = options->turbulence_order;
    rows[3].json["history_frames"] = options->history;
    rows[3].json["startup"] = options->startup;
    rows[3].json["average_frames"] = options->averages;
    nlohmann::json average_coefficients = nlohmann::json::array();  // per axis, one per average
    for (const auto& p : predictors) {
      const auto v = p.coefficients.tail(static_cast<Eigen::Index>(p.average_frames.size()));
      average_coefficients.push_back(std::vector<double>(v.data(), v.data() + v.size()));
    }
    rows[3].json["average_coefficients"] = average_coefficients;
    rows[3].json["regularization"] = predictor_options.regularization;
#ifdef AORL_COMPARE_RL
    if (rl.controller) {
      rows.back().json["policy"] = std::filesystem::absolute(options->policy).string();
      rows.back().json.update(rl.describe());
    }
#endif

    // bound: stationary, from the scenario's spectral model.
    progress_line("bound...");
    const analysis::ScenarioBound bound = analysis::scenario_bound(scenario);
    progress_done();
    // An estimated spectrum (varying vibration, replay) gives the bound of a Gaussian process with that PSD only.
    const std::string bound_label = bound.method == "model" ? "bound" : "bound (Gaussian, estimated PSD)";
    Row bound_row{"bound", bound_label, analysis::to_json(bound), Eigen::MatrixXd::Zero(frequency.size(), 2)};
    bound_row.json["rms"] = bound.bound_rms;
    bound_row.json["rms_x"] = bound_row.json["bound_rms_x"];
    bound_row.json["rms_y"] = bound_row.json["bound_rms_y"];
    bound_row.json["rms_settled"] = bound.bound_rms;
    for (std::size_t axis = 0; axis < 2; ++axis) {
      bound_row.psd.col(static_cast<Eigen::Index>(axis)) = analysis::resample_psd(bound, axis, frequency).col(0);
    }
    rows.push_back(std::move(bound_row));

    // write: the PSD table (x + y), one PSD file per row (x, y) for the figures, the summary, a Markdown table.
    Eigen::MatrixXd table(frequency.size(), static_cast<Eigen::Index>(rows.size()) + 1);
    table.col(0) = frequency;
    std::vector<std::string> columns{"frequency_hz"};
    for (std::size_t i = 0; i < rows.size(); ++i) {
      table.col(static_cast<Eigen::Index>(i) + 1) = rows[i].psd.rowwise().sum();
      columns.push_back(rows[i].key);
      if (!rows[i].psd.allFinite()) continue;  // the bound of a jittering lag has no PSD: no figure line
      Eigen::MatrixXd per_axis(frequency.size(), 3);
      per_axis << frequency, rows[i].psd;
      io::write_csv(dir / ("psd_" + rows[i].key + ".csv"), {"frequency_hz", "psd_x", "psd_y"}, per_axis);
    }
    io::write_csv(dir / "psd.csv", columns, table);

    nlohmann::json summary{
        {"scenario", scenario.name},
        {"seed", options->seed},
        {"seconds", options->seconds},
        {"frames", frames},
        {"settle_seconds", settle_seconds},
        {"identification", {{"seed", id_seed}, {"seconds", id_seconds}, {"gain", search.gain}}},
        {"units", {{"rms", "lambda/D"}, {"psd", "(lambda/D)^2/Hz, x + y, one-sided"}}}};
    for (const Row& row : rows) summary[row.key] = row.json;
    io::write_json(dir / "summary.json", summary);

    std::ofstream md(dir / "table.md");
    md << "| controller | RMS (λ/D) | RMS x | RMS y | RMS after " << settle_seconds << " s |\n"
       << "|---|---|---|---|---|\n";
    std::printf("%s, %.1f s, seed %llu (fitted on seed %llu):\n", scenario.name.c_str(), options->seconds,
                static_cast<unsigned long long>(options->seed), static_cast<unsigned long long>(id_seed));
    for (const Row& row : rows) {
      const auto value = [&](const char* k) { return row.json[k].get<double>(); };
      md << fmt::format("| {} | {:.4f} | {:.4f} | {:.4f} | {:.4f} |\n", row.label, value("rms"), value("rms_x"),
                        value("rms_y"), value("rms_settled"));
      std::printf("  %-22s RMS %.4f lambda/D  (x %.4f, y %.4f; after %.1f s %.4f)\n", row.label.c_str(), value("rms"),
                  value("rms_x"), value("rms_y"), settle_seconds, value("rms_settled"));
    }
    std::printf("-> %s\n", dir.string().c_str());
    if (!options->no_report) render_report(dir);
  });
}

}  // namespace aorl::cli
