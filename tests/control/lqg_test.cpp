#include "aorl/control/lqg.hpp"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/identification.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

/// A vibration mode plus an AR(2) background, as the identification produces.
AxisDisturbanceModel example_model() {
  AxisDisturbanceModel m;
  m.vibrations.push_back({37.0, 0.002, 0.03});
  m.turbulence.coefficients = Eigen::Vector2d(1.6, -0.65);
  m.turbulence.innovation_variance = 1e-3;
  m.noise_variance = 1e-4;
  return m;
}

TEST(Riccati, ScalarEquationMatchesTheClosedForm) {
  // x = a^2 x - a^2 x^2 / (r + x) + q  <=>  x^2 + (r - a^2 r - q) x - q r = 0.
  for (const double a : {0.5, 0.99, 1.3}) {
    const double q = 0.7, r = 0.2;
    const double p = r - a * a * r - q;
    const double expected = 0.5 * (-p + std::sqrt(p * p + 4.0 * q * r));
    const Eigen::MatrixXd x = solve_dare(Eigen::MatrixXd::Constant(1, 1, a), Eigen::MatrixXd::Constant(1, 1, 1.0),
                                         Eigen::MatrixXd::Constant(1, 1, q), Eigen::MatrixXd::Constant(1, 1, r));
    EXPECT_NEAR(x(0, 0), expected, 1e-12 * expected) << "a = " << a;
  }
}

TEST(Riccati, SteadyStateKalmanGainEqualsTheRiccatiSolution) {
  const LqgAxisDesign d = design_lqg_axis(example_model(), 1000.0, 3);
  const Eigen::MatrixXd& a = d.a_d;
  const Eigen::MatrixXd& c = d.c_d;
  const Eigen::MatrixXd& q = d.q_d;
  const double r = d.r;
  // The Riccati solution satisfies its equation.
  const Eigen::MatrixXd& p = d.kalman.prior_covariance;
  const double s = (c * p * c.transpose())(0, 0) + r;
  const Eigen::MatrixXd residual = a * p * a.transpose() - a * p * c.transpose() * c * p * a.transpose() / s + q - p;
  EXPECT_LT(residual.norm(), 1e-10 * p.norm());
  // The time-varying filter, run from the prior cov = Q, converges to the same covariance and gain.
  Eigen::MatrixXd pk = q;
  Eigen::MatrixXd gain;
  for (int t = 0; t < 20000; ++t) {
    const double sk = (c * pk * c.transpose())(0, 0) + r;
    gain = pk * c.transpose() / sk;
    const Eigen::MatrixXd posterior = pk - gain * c * pk;
    pk = a * posterior * a.transpose() + q;
  }
  EXPECT_LT((pk - p).norm(), 1e-8 * p.norm());
  EXPECT_LT((gain - d.kalman.gain).norm(), 1e-8 * d.kalman.gain.norm());
  // The filter is stable: the eigenvalues of A (I - L C) lie inside the unit circle.
  const Eigen::MatrixXd closed = a * (Eigen::MatrixXd::Identity(a.rows(), a.cols()) - d.kalman.gain * c);
  EXPECT_LT(closed.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
}

TEST(Riccati, RegulatorTendsToTheCertaintyEquivalentPredictor) {
  // With a vanishing command penalty a_t = c C_d A_d^tau x - DM_t - (queued commands): K = [-c C_d A_d^tau, 1, 1, 1].
  for (const int lag : {1, 2, 3}) {
    const LqgAxisDesign d = design_lqg_axis(example_model(), 1000.0, lag);
    Eigen::MatrixXd power = Eigen::MatrixXd::Identity(d.a_d.rows(), d.a_d.cols());
    for (int k = 0; k < lag; ++k) power = power * d.a_d;
    const Eigen::RowVectorXd predictor = -units::kRadPerLambdaD * d.c_d * power;
    const Eigen::Index n_d = d.a_d.rows();
    EXPECT_LT((d.feedback.head(n_d) - predictor).norm(), 1e-5 * predictor.norm()) << "lag " << lag;
    for (int k = 0; k < lag; ++k) EXPECT_NEAR(d.feedback[n_d + k], 1.0, 1e-5) << "lag " << lag;
  }
}

TEST(Lqg, TrueModelOfANoiseFreeSinusoidDrivesTheResidualToZero) {
  config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  s.disturbance.vibration = {{0, 23.0, 0.6, 0.3}, {1, 71.0, 0.4, 1.1}};
  s.loop.episode_length = 4000;
  DisturbanceModel model;
  model.rate_hz = 1000.0;
  for (const auto& [f, a] : {std::pair{23.0, 0.6}, std::pair{71.0, 0.4}}) {
    AxisDisturbanceModel axis;
    axis.vibrations.push_back({f, 1e-5, 0.5 * a * a});
    axis.turbulence.coefficients = Eigen::VectorXd::Zero(1);
    axis.turbulence.innovation_variance = 1e-12;
    axis.noise_variance = 1e-8;
    model.axes.push_back(axis);
  }
  Lqg lqg(model, 3);
  loop::TipTiltEnvironment env(s);
  const control::Telemetry t = control::run_closed_loop(env, lqg, 5, 4000);
  // After the filter has locked on (a few hundred frames) the residual is three orders below the amplitude.
  const double late = stats::rms(t.residual.bottomRows(2000)).total;
  EXPECT_LT(late, 1e-3);
  // The integrator on the same realization leaves far more.
  Integrator integrator(0.3);
  const double reference =
      stats::rms(control::run_closed_loop(env, integrator, 5, 4000).residual.bottomRows(2000)).total;
  EXPECT_GT(reference, 0.1);
}

TEST(Identification, PseudoOpenLoopIsTheDisturbanceForTheLinearSensor) {
  const config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  const control::Telemetry t = identification_run(s, 1.0, 2, 0.3);
  EXPECT_LT((pseudo_open_loop(t) - t.disturbance).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(identification_run(s, 1.0, 2, 0.7), Error);  // beyond the stability limit at lag 3
}

TEST(Identification, FindsTheVibrationsOfThePreset) {
  const config::Scenario s = config::load_scenario("vibrations", {"sensor.model=linear"});
  const control::Telemetry t = identification_run(s, 20.0, 11, 0.3);
  const DisturbanceModel m = identify_disturbance(pseudo_open_loop(t), 1000.0);
  ASSERT_EQ(m.axes.size(), 2u);
  for (int axis = 0; axis < 2; ++axis) {
    std::vector<disturbance::VibrationParams> truth;
    for (const auto& v : s.disturbance.vibration) {
      if (v.axis == axis) truth.push_back(v);
    }
    ASSERT_EQ(m.axes[static_cast<std::size_t>(axis)].vibrations.size(), truth.size()) << "axis " << axis;
    for (const auto& v : truth) {
      const Resonance* found = nullptr;
      for (const Resonance& r : m.axes[static_cast<std::size_t>(axis)].vibrations) {
        if (std::abs(r.frequency_hz - v.frequency_hz) < 0.02) found = &r;
      }
      ASSERT_NE(found, nullptr) << v.frequency_hz << " Hz";
      EXPECT_NEAR(std::sqrt(2.0 * found->variance), v.amplitude, 0.05 * v.amplitude) << v.frequency_hz << " Hz";
      EXPECT_LT(found->damping, 1e-3) << v.frequency_hz << " Hz";  // a pure sinusoid: the narrowest allowed
    }
  }
}

TEST(Lqg, IdentifiedOnOneSeedBeatsTheIntegratorOnAnother) {
  for (const char* preset : {"vibrations", "powerlaw"}) {
    config::Scenario s = config::load_scenario(preset, {"sensor.model=linear"});
    const control::Telemetry id = identification_run(s, 20.0, 101, 0.3);
    Lqg lqg(identify_disturbance(pseudo_open_loop(id), 1000.0), 3);
    s.loop.episode_length = 5000;
    loop::TipTiltEnvironment env(s);
    const double lqg_rms = stats::rms(control::run_closed_loop(env, lqg, 7, 5000).residual).total;
    Integrator integrator(std::string(preset) == "vibrations" ? 0.286 : 0.387);
    const double int_rms = stats::rms(control::run_closed_loop(env, integrator, 7, 5000).residual).total;
    EXPECT_LT(lqg_rms, 0.9 * int_rms) << preset;
    if (std::string(preset) == "vibrations") {
      EXPECT_LT(lqg_rms, 0.2 * int_rms);
    }
  }
}

}  // namespace
}  // namespace aorl::control
