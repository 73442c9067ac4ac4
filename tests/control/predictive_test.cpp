#include "aorl/control/predictive.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "aorl/analysis/bound.hpp"
#include "aorl/control/closed_loop.hpp"
#include "aorl/control/identification.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

/// x_t = a1 x_{t-1} + a2 x_{t-2} + e_t, var(e) = 1, after a burn-in.
Eigen::VectorXd ar2_series(double a1, double a2, Eigen::Index n, std::uint64_t seed) {
  Rng rng = RandomStreams(seed).stream("test");
  Eigen::VectorXd x(n);
  double x1 = 0.0, x2 = 0.0;
  for (Eigen::Index t = -1000; t < n; ++t) {
    const double v = a1 * x1 + a2 * x2 + standard_normal(rng);
    x2 = x1;
    x1 = v;
    if (t >= 0) x[t] = v;
  }
  return x;
}

/// Mean squared error of `p` on `x` (every window).
double test_error(const LinearPredictor& p, const Eigen::VectorXd& x) {
  const auto n = p.coefficients.size();
  double e = 0.0;
  Eigen::Index count = 0;
  for (Eigen::Index t = n - 1; t + p.horizon_frames < x.size(); ++t) {
    double y = p.mean;
    for (Eigen::Index k = 0; k < n; ++k) y += p.coefficients[k] * (x[t - k] - p.mean);
    e += (x[t + p.horizon_frames] - y) * (x[t + p.horizon_frames] - y);
    ++count;
  }
  return e / static_cast<double>(count);
}

TEST(Predictor, ReachesTheInnovationVarianceOfAKnownAr2Process) {
  const double a1 = 1.6, a2 = -0.8;
  const Eigen::VectorXd train = ar2_series(a1, a2, 50000, 1);
  const Eigen::VectorXd test = ar2_series(a1, a2, 50000, 2);
  const LinearPredictor one = fit_predictor(train, 1, {.history_frames = 10, .regularization = 1e-8});
  EXPECT_NEAR(one.coefficients[0], a1, 0.01);
  EXPECT_NEAR(one.coefficients[1], a2, 0.01);
  EXPECT_LT(one.coefficients.tail(8).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_NEAR(test_error(one, test), 1.0, 0.03);
  EXPECT_NEAR(one.fit_error_variance, 1.0, 0.03);
  // Three frames ahead: var(e) (1 + psi_1^2 + psi_2^2) with psi_1 = a1, psi_2 = a1^2 + a2.
  const LinearPredictor three = fit_predictor(train, 3, {.history_frames = 10, .regularization = 1e-8});
  const double psi2 = a1 * a1 + a2;
  EXPECT_NEAR(test_error(three, test), 1.0 + a1 * a1 + psi2 * psi2, 0.03 * (1.0 + a1 * a1 + psi2 * psi2));
}

TEST(Predictor, RejectsTooShortSeriesAndMismatchedHorizons) {
  EXPECT_THROW(fit_predictor(Eigen::VectorXd::Zero(100), 3, {.history_frames = 32, .regularization = 1e-6}), Error);
  const LinearPredictor p =
      fit_predictor(ar2_series(0.5, 0.0, 2000, 3), 2, {.history_frames = 8, .regularization = 1e-6});
  EXPECT_THROW(PredictiveController({p, p}, 3), Error);
  EXPECT_NO_THROW(PredictiveController({p, p}, 2));
}

TEST(Predictive, ClosedLoopResidualIsThePredictionErrorTauFramesAhead) {
  // The timing: with DM_t = DM_{t-1} + a_{t-tau} the correction at frame t used the data up to t - tau, so a
  // predictor fitted tau frames ahead leaves, in closed loop on a new realization, its own prediction error.
  for (const int lag : {1, 3}) {
    config::Scenario s =
        config::load_scenario("powerlaw", {"sensor.model=linear", fmt::format("loop.lag_frames={}", lag)});
    const Eigen::MatrixXd pol = pseudo_open_loop(identification_run(s, 20.0, 21, 0.2));
    std::vector<LinearPredictor> predictors;
    for (int axis = 0; axis < 2; ++axis)
      predictors.push_back(fit_predictor(pol.col(axis), lag, {.history_frames = 32, .regularization = 1e-6}));
    PredictiveController controller(predictors, lag);
    s.loop.episode_length = 20000;
    loop::TipTiltEnvironment env(s);
    const control::Telemetry t = control::run_closed_loop(env, controller, 22, 20000);
    const double closed = stats::rms(t.residual.bottomRows(19000)).total;
    const double fitted = std::sqrt(predictors[0].fit_error_variance + predictors[1].fit_error_variance);
    EXPECT_NEAR(closed, fitted, 0.05 * fitted) << "lag " << lag;
  }
}

// PredictorOptions::startup: predictors of 1, 2, 4, ... frames carry the controller through the first n frames after
// a reset, where the long predictor would read missing frames as the mean; once n frames have been seen both
// controllers predict from the same pseudo-open-loop history, so from n + lag frames on their residuals are equal.
TEST(Predictive, StartupPredictorsRemoveTheTransientOfALongHistory) {
  config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear"});
  const Eigen::MatrixXd pol = pseudo_open_loop(identification_run(s, 20.0, 41, 0.3));
  const int n = 512, lag = 3;
  std::vector<LinearPredictor> plain, started;
  for (int axis = 0; axis < 2; ++axis) {
    plain.push_back(fit_predictor(pol.col(axis), lag, {.history_frames = n, .regularization = 1e-6}));
    started.push_back(
        fit_predictor(pol.col(axis), lag, {.history_frames = n, .regularization = 1e-6, .startup = true}));
  }
  ASSERT_EQ(plain[0].startup.size(), 0U);
  ASSERT_EQ(started[0].startup.size(), 9U);  // 1, 2, 4, .., 256
  EXPECT_EQ(started[0].startup.front().coefficients.size(), 1);
  EXPECT_EQ(started[0].startup.back().coefficients.size(), 256);
  EXPECT_TRUE(started[0].coefficients.isApprox(plain[0].coefficients));
  s.loop.episode_length = 2000;
  loop::TipTiltEnvironment env_plain(s), env_started(s);
  PredictiveController without(plain, lag), with(started, lag);
  const control::Telemetry a = control::run_closed_loop(env_plain, without, 42, 2000);
  const control::Telemetry b = control::run_closed_loop(env_started, with, 42, 2000);
  // (the first lag frames are uncorrected whatever the controller)
  const double first_without = stats::rms(a.residual.middleRows(lag, n - lag)).total;
  const double first_with = stats::rms(b.residual.middleRows(lag, n - lag)).total;
  const Eigen::Index later = 2000 - n - lag;
  const double steady = stats::rms(b.residual.bottomRows(later)).total;
  // (measured: 0.173 with, 0.185 without, 0.176 later; on the power law preset over 10 s with n = 1000 the
  // transient is far larger: 0.169 with, 0.277 without, benchmarks/RESULTS.md)
  EXPECT_LT(first_with, 1.02 * steady) << first_with << " vs " << steady;
  EXPECT_GT(first_without, 1.04 * first_with) << first_without << " vs " << first_with;
  EXPECT_LT((a.residual.bottomRows(later) - b.residual.bottomRows(later)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(ExponentialAverages, AreBiasCorrectedWeightedMeansOfThePast) {
  ExponentialAverages a({1.0, 10.0, 1000.0});
  ASSERT_EQ(a.size(), 3U);
  a.push(2.0);  // the first value is every average's value
  for (std::size_t j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(a.value(j), 2.0);
  for (int t = 0; t < 50; ++t) a.push(2.0);  // a constant stays itself
  for (std::size_t j = 0; j < 3; ++j) EXPECT_NEAR(a.value(j), 2.0, 1e-12);
  a.push(5.0);
  EXPECT_DOUBLE_EQ(a.value(0), 5.0);  // tau = 1: the last value
  // tau = 10 after 51 values of 2 and one of 5: weights 0.1 on the newest, (0.9^52 normalisation)
  const double w = 1.0 - std::pow(0.9, 52);
  EXPECT_NEAR(a.value(1), (0.1 * 5.0 + 2.0 * (w - 0.1)) / w, 1e-12);
  a.reset();
  a.push(-1.0);
  EXPECT_DOUBLE_EQ(a.value(2), -1.0);
  EXPECT_THROW(ExponentialAverages({0.5}), Error);
}

// A dozen averages between 10 and 1000 frames beside 20 past values carry the long past: on the power law the
// predictor with them (and its settling predictors for the first 6000 frames) leaves, in closed loop over a minute,
// within 3 % of the infinite-past bound and well below 20 past values alone, and its closed-loop residual is about its
// own fit error (the controller computes the averages as the fit does).
TEST(Predictive, AveragesOfThePastApproachTheBoundOnThePowerLaw) {
  config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear"});
  const analysis::ScenarioBound bound = analysis::scenario_bound(s, {1 << 14, 1e-6, {}, 1 << 16, 1});
  const Eigen::MatrixXd pol = pseudo_open_loop(identification_run(s, 60.0, 31, 0.3));
  const std::vector<double> taus{1000, 10, 20, 30, 50, 70, 100, 150, 200, 300, 500, 700};  // sorted by the fit
  std::vector<LinearPredictor> plain, averaged;
  for (int axis = 0; axis < 2; ++axis) {
    plain.push_back(fit_predictor(pol.col(axis), 3, {.history_frames = 20, .regularization = 1e-6, .startup = true}));
    averaged.push_back(fit_predictor(
        pol.col(axis), 3,
        {.history_frames = 20, .regularization = kAveragesRegularization, .startup = true, .average_frames = taus}));
  }
  ASSERT_EQ(averaged[0].coefficients.size(), 20 + 12);
  EXPECT_EQ(averaged[0].history(), 20);
  EXPECT_EQ(averaged[0].average_frames.front(), 10.0);
  EXPECT_EQ(averaged[0].settle_frames(), 6000);
  ASSERT_EQ(averaged[0].settling.size(), 12U);  // with 0, 1, .., 11 of the averages
  EXPECT_EQ(averaged[0].settling[3].average_frames.size(), 3U);
  s.loop.episode_length = 60000;
  const auto closed_loop = [&](const std::vector<LinearPredictor>& predictors) {
    PredictiveController controller(predictors, 3);
    loop::TipTiltEnvironment env(s);
    return stats::rms(control::run_closed_loop(env, controller, 32, 60000).residual.bottomRows(59000)).total;
  };
  const double with = closed_loop(averaged), without = closed_loop(plain);
  const double fitted = std::sqrt(averaged[0].fit_error_variance + averaged[1].fit_error_variance);
  const double fitted_without = std::sqrt(plain[0].fit_error_variance + plain[1].fit_error_variance);
  std::printf("bound %.4f, 20 past values %.4f (fit %.4f), with 12 averages %.4f (fit %.4f), integrator %.4f\n",
              bound.bound_rms, without, fitted_without, with, fitted, bound.integrator_rms);
  EXPECT_LT(with, 0.97 * without);
  EXPECT_LT(fitted, 0.97 * fitted_without);
  EXPECT_LT(with, 1.03 * bound.bound_rms);
  EXPECT_NEAR(with, fitted, 0.06 * fitted);
}

TEST(Predictive, LongHistoryOnThePowerLawApproachesTheBound) {
  config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear"});
  const analysis::ScenarioBound bound = analysis::scenario_bound(s, {1 << 14, 1e-6, {}, 1 << 16, 1});
  const Eigen::MatrixXd pol = pseudo_open_loop(identification_run(s, 60.0, 31, 0.3));
  std::vector<LinearPredictor> predictors;
  for (int axis = 0; axis < 2; ++axis)
    predictors.push_back(fit_predictor(pol.col(axis), 3, {.history_frames = 128, .regularization = 1e-7}));
  PredictiveController controller(predictors, 3);
  s.loop.episode_length = 20000;
  loop::TipTiltEnvironment env(s);
  const double rms = stats::rms(control::run_closed_loop(env, controller, 32, 20000).residual.bottomRows(19000)).total;
  EXPECT_GT(rms, 0.97 * bound.bound_rms);
  EXPECT_LT(rms, 1.10 * bound.bound_rms);
  EXPECT_LT(rms, 0.8 * bound.integrator_rms);
}

}  // namespace
}  // namespace aorl::control
