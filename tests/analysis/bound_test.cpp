#include "aorl/analysis/bound.hpp"

#include <cmath>
#include <complex>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <string>

#include <Eigen/QR>
#include <gtest/gtest.h>

#include "aorl/config/scenario.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/io/files.hpp"
#include "../support/command.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/delay.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::analysis {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// S(omega) = var(e) / |1 - phi e^{-i omega}|^2 on M points.
Eigen::VectorXd ar1_spectrum(double phi, double innovation, int m) {
  Eigen::VectorXd s(m);
  for (int k = 0; k < m; ++k) {
    s[k] = innovation / std::norm(1.0 - phi * std::polar(1.0, -kTwoPi * k / m));
  }
  return s;
}

TEST(Bound, Ar1FactorisationGivesTheInnovationAndWoldCoefficients) {
  const double phi = 0.9, innovation = 0.3;
  const SpectralFactor f = spectral_factor(ar1_spectrum(phi, innovation, 4096), 8);
  EXPECT_NEAR(f.variance, innovation / (1.0 - phi * phi), 1e-9);
  EXPECT_NEAR(f.innovation_variance, innovation, 1e-9);
  for (int k = 0; k < 8; ++k) EXPECT_NEAR(f.wold[k], std::pow(phi, k), 1e-9) << "psi_" << k;
}

TEST(Bound, Ar1PredictionErrorEqualsTheClosedForm) {
  for (const double phi : {-0.5, 0.3, 0.95}) {
    const double innovation = 1.7;
    const Eigen::VectorXd s = ar1_spectrum(phi, innovation, 1 << 14);
    const SpectralFactor f = spectral_factor(s, 10);
    const Eigen::VectorXd r = autocovariance_from_spectrum(s, 40);
    for (const int tau : {1, 3, 10}) {
      const double exact = ar1_prediction_error_variance(phi, innovation, tau);
      EXPECT_NEAR(prediction_error_variance(f, tau), exact, 1e-8 * exact) << "phi " << phi << " tau " << tau;
      // An AR(1) needs a memory of one frame: every longer memory gives the same error.
      EXPECT_NEAR(finite_memory_prediction_error(r, 0.0, tau, 1), exact, 1e-8 * exact);
      EXPECT_NEAR(finite_memory_prediction_error(r, 0.0, tau, 20), exact, 1e-8 * exact);
    }
  }
}

TEST(Bound, ShownLagProbabilitiesAreThoseOfTheSimulatorsJitteringLag) {
  EXPECT_EQ(loop::shown_lag_probabilities(3, 0), std::vector<double>{1.0});
  const std::vector<std::vector<double>> expected{{0.5, 0.5}, {1.0 / 3.0, 4.0 / 9.0, 2.0 / 9.0}};
  for (const int jitter : {1, 2}) {
    const std::vector<double> q = loop::shown_lag_probabilities(2, jitter);
    ASSERT_EQ(q.size(), expected[jitter - 1].size());
    for (std::size_t i = 0; i < q.size(); ++i) EXPECT_NEAR(q[i], expected[jitter - 1][i], 1e-15);

    // Every command moves the corrector by 1 mrad, so the position a frame shows names the command behind it.
    const int frames = 20000;
    const config::Scenario s = config::load_scenario(
        "lab-powerlaw", {"loop.lag_jitter_frames=" + std::to_string(jitter), "loop.episode_length=" +
                         std::to_string(frames), "loop.stroke_limit_rad=1000", "loop.action_limit_rad=1"});
    loop::TipTiltEnvironment env(s);
    env.reset(7);
    std::vector<double> shown(q.size(), 0.0);
    double counted = 0.0;
    const Eigen::Vector2d step_rad(1e-3, 0.0);
    for (int t = 0; t < frames; ++t) {
      const loop::Step& step = env.step(step_rad);
      const long command = std::lround(step.correction[0] / 1e-3) - 1;  // P_k = (k + 1) mrad
      if (command < 0) continue;
      const long lag = (t + 1) - command;
      ASSERT_GE(lag, 2);
      ASSERT_LE(lag, 2 + jitter);
      shown[static_cast<std::size_t>(lag - 2)] += 1.0;
      counted += 1.0;
    }
    for (std::size_t i = 0; i < q.size(); ++i) EXPECT_NEAR(shown[i] / counted, q[i], 0.015) << "jitter " << jitter;
  }
}

TEST(Bound, Ar1MixtureErrorEqualsTheClosedForm) {
  // psi_k = phi^k: the error is var(e) / (1 - phi^2) [sum_i q_i (1 - phi^(2 j_i)) + Var_q(phi^j)], j_i = 2 + i.
  const double phi = 0.9, innovation = 0.7;
  const Eigen::VectorXd s = ar1_spectrum(phi, innovation, 1 << 14);
  const SpectralFactor f = spectral_factor(s, 2000);
  const Eigen::VectorXd r = autocovariance_from_spectrum(s, 40);
  EXPECT_DOUBLE_EQ(mixture_prediction_error_variance(f, 3, {1.0}), prediction_error_variance(f, 3));
  for (const int jitter : {1, 2}) {
    const std::vector<double> q = loop::shown_lag_probabilities(2, jitter);
    double future = 0.0, mean = 0.0, square = 0.0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      const double lead = std::pow(phi, 2.0 + static_cast<double>(i));
      future += q[i] * (1.0 - lead * lead);
      mean += q[i] * lead;
      square += q[i] * lead * lead;
    }
    const double exact = innovation / (1.0 - phi * phi) * (future + square - mean * mean);
    EXPECT_NEAR(mixture_prediction_error_variance(f, 2, q), exact, 1e-8 * exact) << "jitter " << jitter;
    // The best prediction is a multiple of x_t: one frame of memory is enough.
    EXPECT_NEAR(finite_memory_mixture_error(r, 0.0, 2, q, 1), exact, 1e-8 * exact);
    EXPECT_NEAR(finite_memory_mixture_error(r, 0.0, 2, q, 20), exact, 1e-8 * exact);
    // It lies above the lags' q-weighted errors by the spread of the predictions.
    EXPECT_GT(exact, q[0] * ar1_prediction_error_variance(phi, innovation, 2) +
                         q[1] * ar1_prediction_error_variance(phi, innovation, 3));
  }
}

TEST(Bound, AControllerThatKnowsThePastDisturbanceReachesTheJitterBound) {
  // lab-powerlaw without noise, the lag fixed at 2 frames and jittering in 2-3. The 10-frame predictor of each,
  // P_s = w^T (d_s .. d_{s-9}) fitted by least squares to d_{s+2}, or to (d_{s+2} + d_{s+3}) / 2 for the jitter, on an
  // open-loop realization, flies the simulator on another one with the past disturbance known: its residual is the
  // finite-memory bound's. Each realization is scaled to the preset's RMS, which moves its high frequencies by several
  // per cent: the two lags fly the same realization and their ratio is checked tightly, each level loosely.
  const int frames = 1 << 15, memory = 10;
  config::Scenario s = config::load_scenario(
      "lab-powerlaw", {"sensor.noise_rms=0", "loop.episode_length=" + std::to_string(frames),
                       "loop.stroke_limit_rad=1000", "loop.action_limit_rad=1000"});
  BoundOptions options;
  options.memories_frames = {memory};
  options.estimate_frames = 4096;  // the integrator's simulation, not needed here

  disturbance::Sum source = loop::make_disturbance(s.disturbance);
  source.reset(RandomStreams(11), static_cast<std::size_t>(frames), s.loop.rate_hz);
  Eigen::VectorXd d(frames), value(2);
  for (int t = 0; t < frames; ++t) {
    source.value(static_cast<std::size_t>(t), value);
    d[t] = value[0];
  }
  const auto fit = [&](int jitter) {
    const std::vector<double> q = loop::shown_lag_probabilities(2, jitter);
    const int rows = frames - memory - 3;
    Eigen::MatrixXd x(rows, memory);
    Eigen::VectorXd y = Eigen::VectorXd::Zero(rows);
    for (int i = 0; i < rows; ++i) {
      const int t = i + memory - 1;
      for (int k = 0; k < memory; ++k) x(i, k) = d[t - k];
      for (std::size_t j = 0; j < q.size(); ++j) y[i] += q[j] * d[t + 2 + static_cast<int>(j)];
    }
    return Eigen::VectorXd(x.colPivHouseholderQr().solve(y));
  };
  const auto fly = [&](const config::Scenario& scenario, const Eigen::VectorXd& w) {
    loop::TipTiltEnvironment env(scenario);
    std::vector<double> past{env.reset(12)[0]};  // no noise, nothing shown yet: o_0 = d_0
    double position = 0.0, sum = 0.0, count = 0.0;
    for (int t = 0; t < frames - 1; ++t) {
      double next = 0.0;
      for (int k = 0; k < memory && k < static_cast<int>(past.size()); ++k) next += w[k] * past[past.size() - 1 - k];
      const Eigen::Vector2d action(units::lambda_d_to_rad(next - position), 0.0);
      position = next;
      const loop::Step& step = env.step(action);
      past.push_back(step.disturbance[0]);
      if (t >= 100) {
        sum += step.residual[0] * step.residual[0];
        count += 1.0;
      }
    }
    return sum / count;
  };

  const double fixed_floor = scenario_bound(s, options).axes[0].finite_memory_error_variance[0];
  const double fixed = fly(s, fit(0));
  s.loop.lag_jitter_frames = 1;
  const double jitter_floor = scenario_bound(s, options).axes[0].finite_memory_error_variance[0];
  const double jitter = fly(s, fit(1));
  std::printf("10-frame floor / measured: lag 2 %.3e / %.3e, lag 2-3 %.3e / %.3e\n", fixed_floor, fixed, jitter_floor,
              jitter);
  EXPECT_GT(jitter_floor, 1.3 * fixed_floor);  // the jitter costs a lot: the check below tells the two apart
  EXPECT_NEAR(jitter / fixed, jitter_floor / fixed_floor, 0.03 * jitter_floor / fixed_floor);
  for (const auto& [measured, floor] : {std::pair{fixed, fixed_floor}, std::pair{jitter, jitter_floor}}) {
    EXPECT_GT(measured, 0.8 * floor);
    EXPECT_LT(measured, 1.25 * floor);
  }
}

TEST(Bound, ALagHeldOverSeveralCommandsIsRefused) {
  const config::Scenario s =
      config::load_scenario("lab-powerlaw", {"loop.lag_jitter_frames=1", "loop.lag_jitter_dwell_frames=10"});
  EXPECT_THROW(scenario_bound(s), Error);
}

TEST(Bound, Ma1ErrorIsTheInnovationThenTheVariance) {
  // x_t = e_t + theta e_{t-1}, invertible: one step ahead the error is var(e), two or more it is var(x).
  const double theta = 0.6, innovation = 2.0;
  const int m = 4096;
  Eigen::VectorXd s(m);
  for (int k = 0; k < m; ++k) s[k] = innovation * std::norm(1.0 + theta * std::polar(1.0, -kTwoPi * k / m));
  const SpectralFactor f = spectral_factor(s, 4);
  EXPECT_NEAR(prediction_error_variance(f, 1), innovation, 1e-9);
  EXPECT_NEAR(prediction_error_variance(f, 2), innovation * (1 + theta * theta), 1e-9);
  EXPECT_NEAR(prediction_error_variance(f, 4), innovation * (1 + theta * theta), 1e-9);
}

TEST(Bound, RejectsSpectraWithZeros) {
  Eigen::VectorXd s = Eigen::VectorXd::Ones(64);
  s[3] = 0.0;
  EXPECT_THROW(spectral_factor(s, 3), Error);
}

TEST(Bound, NoiseFreeVibrationsArePerfectlyPredictable) {
  const config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  const ScenarioBound b = scenario_bound(s);
  EXPECT_EQ(b.method, "model");
  EXPECT_EQ(b.horizon_frames, 3);
  EXPECT_DOUBLE_EQ(b.bound_rms, 0.0);
  // Three lines of variance a^2/2 per axis: 0.5^2/2 + 0.25^2/2 + 0.125^2/2.
  EXPECT_NEAR(b.axes[0].variance, 0.5 * (0.25 + 0.0625 + 0.015625), 1e-12);
  for (double r : b.finite_memory_rms) EXPECT_LT(r, 1e-4);
  // The integrator on the same lines: the preset's optimum near 0.29, RMS near 0.38 lambda/D.
  EXPECT_NEAR(b.integrator_gain, 0.29, 0.02);
  EXPECT_NEAR(b.integrator_rms, 0.38, 0.02);
}

TEST(Bound, VibrationsUnderAJitteringLagLeaveTheSpreadOfTheirValues) {
  // Known exactly from the past, each line still differs between the two lags a position may be shown at: with
  // q = {1/2, 1/2} it leaves E[(x_{t+2} - x_{t+3})^2] / 4 = v (1 - cos omega) / 2, v = a^2 / 2.
  config::Scenario s = config::load_scenario("lab-vibrations", {"sensor.noise_rms=0", "loop.lag_jitter_frames=1"});
  BoundOptions options;
  options.memories_frames = {1000};
  options.estimate_frames = 4096;
  const ScenarioBound b = scenario_bound(s, options);
  double expected = 0.0;
  for (const auto& v : s.disturbance.vibration) {
    if (v.axis != 0) continue;
    const double omega = kTwoPi * v.frequency_hz / s.loop.rate_hz;
    expected += 0.5 * v.amplitude * v.amplitude * (1.0 - std::cos(omega)) / 2.0;
  }
  ASSERT_GT(expected, 0.0);
  EXPECT_NEAR(b.axes[0].error_variance, expected, 1e-12 * expected);
  // A long memory comes down to it (the finite-memory solve knows nothing of the closed form).
  EXPECT_GE(b.axes[0].finite_memory_error_variance[0], (1.0 - 1e-6) * expected);
  EXPECT_LT(b.axes[0].finite_memory_error_variance[0], 1.02 * expected);
}

TEST(Bound, IntegratorModelMatchesTheRejectionTransferFunction) {
  // Lines only: the stationary residual is sum a^2/2 |E(f)|^2 with the tested integrator_rejection.
  const config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  const ScenarioBound b = scenario_bound(s);
  double e = 0.0;
  for (const auto& v : s.disturbance.vibration) {
    e += 0.5 * v.amplitude * v.amplitude *
         std::norm(stats::integrator_rejection(v.frequency_hz, b.integrator_gain, 3, s.loop.rate_hz));
  }
  EXPECT_NEAR(b.integrator_rms, std::sqrt(e), 1e-12);
}

TEST(Bound, PowerLawBoundIsAThirdBelowTheIntegrator) {
  const config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear"});
  const ScenarioBound b = scenario_bound(s);
  EXPECT_NEAR(b.axes[0].variance, 1.0, 1e-9);
  EXPECT_NEAR(b.axes[1].variance, 1.0, 1e-9);
  // The optimal integrator on the model agrees with the preset's gain search (0.387, RMS 0.238 on one realization).
  EXPECT_NEAR(b.integrator_gain, 0.387, 0.01);
  EXPECT_NEAR(b.integrator_rms, 0.24, 0.01);
  const double reduction = 1.0 - b.bound_rms / b.integrator_rms;
  EXPECT_GT(reduction, 0.25);
  EXPECT_LT(reduction, 0.36);
  // Finite memories: monotone, above the floored infinite-memory bound up to the floor's effect.
  ASSERT_EQ(b.finite_memory_rms.size(), 3u);
  EXPECT_GT(b.finite_memory_rms[0], b.finite_memory_rms[1]);
  EXPECT_GT(b.finite_memory_rms[1], b.finite_memory_rms[2]);
  EXPECT_NEAR(b.finite_memory_rms[2], b.bound_rms, 0.03 * b.bound_rms);
}

TEST(Bound, ResidualPsdIntegratesToTheBound) {
  for (const char* noise : {"sensor.noise_rms=0.0", "sensor.noise_rms=0.05"}) {
    const config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear", noise});
    const ScenarioBound b = scenario_bound(s);
    const double df = b.frequency_hz[1] - b.frequency_hz[0];
    for (const AxisBound& a : b.axes) {
      EXPECT_NEAR(a.residual_psd.sum() * df, a.error_variance, 1e-3 * a.error_variance) << noise;
      EXPECT_NEAR(a.disturbance_psd.sum() * df, 1.0, 1e-9);
    }
  }
}

TEST(Bound, NoiseRaisesTheBoundAndLinesStayFree) {
  const ScenarioBound quiet = scenario_bound(config::load_scenario("powerlaw", {"sensor.model=linear"}));
  const ScenarioBound noisy =
      scenario_bound(config::load_scenario("powerlaw", {"sensor.model=linear", "sensor.noise_rms=0.1"}));
  EXPECT_GT(noisy.bound_rms, quiet.bound_rms);
  // With noise the spectrum has no zero band and needs no floor: the exact bound of a 1000-frame memory lies just
  // above the infinite-past one.
  EXPECT_GT(noisy.finite_memory_rms[2], noisy.bound_rms);
  EXPECT_LT(noisy.finite_memory_rms[2], 1.02 * noisy.bound_rms);
  const ScenarioBound lines =
      scenario_bound(config::load_scenario("vibrations", {"sensor.model=linear", "sensor.noise_rms=0.1"}));
  EXPECT_LT(lines.bound_rms, 1e-6);
}

TEST(Bound, SourcesWithoutAModelAreEstimated) {
  config::Scenario s = config::load_scenario("varying-vibration");
  BoundOptions options;
  options.estimate_frames = 1 << 16;
  options.memories_frames = {10, 100000};  // the second is longer than the estimated spectrum resolves: left out
  const ScenarioBound b = scenario_bound(s, options);
  EXPECT_EQ(b.method, "estimated");
  EXPECT_EQ(b.memories_frames, std::vector<int>{10});
  EXPECT_EQ(b.horizon_frames, 2);
  EXPECT_GE(b.bound_rms, 0.0);
  EXPECT_LT(b.bound_rms, b.integrator_rms);
}

/// Runs the aorl tool with `args`; returns its exit status.
int run_aorl(const std::string& args) { return test_support::run_aorl(args).status; }

std::filesystem::path fresh_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("aorl_peer_" + name);
  std::filesystem::remove_all(dir);
  return dir;
}

TEST(BoundCli, WritesTheBoundAndTheIntegrator) {
  const auto dir = fresh_dir("bound");
  ASSERT_EQ(run_aorl("bound --scenario powerlaw --memory 10 --out " + dir.string()), 0);
  const nlohmann::json s = io::read_json(dir / "summary.json");
  EXPECT_NEAR(s.at("bound_rms").get<double>(), scenario_bound(config::load_scenario("powerlaw")).bound_rms, 1e-12);
  EXPECT_GT(s.at("integrator_rms").get<double>(), s.at("bound_rms").get<double>());
  EXPECT_EQ(s.at("horizon_frames"), 3);
  EXPECT_TRUE(std::filesystem::exists(dir / "bound_psd.csv"));
  EXPECT_NE(run_aorl("bound --scenario powerlaw --psd-floor 0 --out " + dir.string()), 0);
}

TEST(BoundCli, AJitteringLagSimulatesTheIntegrator) {
  const auto dir = fresh_dir("bound_jitter");
  ASSERT_EQ(run_aorl("bound --scenario lab-powerlaw --set loop.lag_jitter_frames=1 --estimate-frames 4096 --out " +
                     dir.string()),
            0);
  const nlohmann::json s = io::read_json(dir / "summary.json");
  EXPECT_EQ(s.at("lag_jitter_frames"), 1);
  EXPECT_EQ(s.at("integrator_method"), "simulated");
  EXPECT_NEAR(s.at("integrator_seconds").get<double>(), 4096 / 18.0, 1e-9);
  EXPECT_EQ(s.at("shown_lag_probabilities"), (std::vector<double>{0.5, 0.5}));
  EXPECT_GT(s.at("integrator_rms").get<double>(), s.at("bound_rms").get<double>());
}

TEST(CompareCli, OneRowPerControllerOnTheSameRealization) {
  const auto dir = fresh_dir("compare");
  ASSERT_EQ(run_aorl("compare --scenario vibrations --set sensor.model=linear --seconds 2 --id-seconds 5 "
                     "--settle-seconds 0.5 --out " +
                     dir.string()),
            0);
  const nlohmann::json s = io::read_json(dir / "summary.json");
  for (const char* key : {"open_loop", "integrator", "lqg", "predictive", "bound"}) {
    ASSERT_TRUE(s.contains(key)) << key;
    EXPECT_GE(s[key].at("rms").get<double>(), 0.0) << key;
  }
  EXPECT_FALSE(s.contains("rl"));
  EXPECT_NE(s.at("identification").at("seed"), s.at("seed"));
  // Open loop: the three lines per axis, sqrt(2 (0.5^2 + 0.25^2 + 0.125^2) / 2) over whole periods, roughly.
  EXPECT_NEAR(s["open_loop"]["rms"].get<double>(), 0.572, 0.01);
  EXPECT_LT(s["lqg"]["rms_settled"].get<double>(), 0.1 * s["integrator"]["rms"].get<double>());
  EXPECT_LT(s["predictive"]["rms_settled"].get<double>(), 0.1 * s["integrator"]["rms"].get<double>());
  EXPECT_DOUBLE_EQ(s["bound"]["rms"].get<double>(), 0.0);
  const io::CsvTable psd = io::read_csv(dir / "psd.csv");
  EXPECT_EQ(psd.columns, (std::vector<std::string>{"frequency_hz", "open_loop", "integrator", "lqg", "predictive",
                                                   "bound"}));
  // One PSD file per row (x and y) and one telemetry file per controller, drawn by the report at the end.
  for (const char* key : {"open_loop", "integrator", "lqg", "predictive", "bound"}) {
    EXPECT_EQ(io::read_csv(dir / (std::string("psd_") + key + ".csv")).columns,
              (std::vector<std::string>{"frequency_hz", "psd_x", "psd_y"}))
        << key;
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "telemetry_lqg.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "figures" / "psd.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "figures" / "timeseries.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "index.html"));
  EXPECT_TRUE(std::filesystem::exists(dir / "table.md"));
  // The evaluation seed must differ from the identification seed.
  EXPECT_NE(run_aorl("compare --scenario vibrations --seconds 1 --seed 3 --id-seed 3 --out " + dir.string()), 0);
}

}  // namespace
}  // namespace aorl::analysis
