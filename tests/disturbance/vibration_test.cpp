// Sinusoidal and varying vibrations: frequency, amplitude, phase draws and the redraw schedule.

#include <cmath>
#include <complex>
#include <numbers>
#include <set>

#include <Eigen/QR>
#include <gtest/gtest.h>

#include "aorl/core/error.hpp"
#include "aorl/disturbance/sources.hpp"

namespace aorl::disturbance {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

Eigen::VectorXd run_axis(Source& source, std::size_t n, int axis) {
  Eigen::VectorXd values(static_cast<Eigen::Index>(n));
  Eigen::VectorXd out(2);
  for (std::size_t k = 0; k < n; ++k) {
    out.setZero();
    source.add_to(k, out);
    values(static_cast<Eigen::Index>(k)) = out(axis);
  }
  return values;
}

// |sum_k x_k exp(-i 2 pi f k / rate)| for an arbitrary frequency.
double dft_magnitude(const Eigen::VectorXd& x, double frequency_hz, double rate_hz) {
  std::complex<double> sum = 0.0;
  for (Eigen::Index k = 0; k < x.size(); ++k) sum += x(k) * std::polar(1.0, -kTwoPi * frequency_hz * k / rate_hz);
  return std::abs(sum);
}

TEST(Vibration, FixedPhaseMatchesFormulaAndDftPeak) {
  Vibration vibration({.axis = 0, .frequency_hz = 13.0, .amplitude = 0.5, .phase_rad = 0.3});
  Rng rng = RandomStreams(1).stream("disturbance");
  vibration.reset(rng, 1000, 1000.0);
  const Eigen::VectorXd x = run_axis(vibration, 1000, 0);
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    EXPECT_NEAR(x(k), 0.5 * std::sin(kTwoPi * 13.0 * k / 1000.0 + 0.3), 1e-12);
  }
  // One second at 1 kHz: bins of 1 Hz; all the power in bin 13 with amplitude 2 |X| / n.
  double largest_other = 0.0;
  for (int bin = 0; bin <= 500; ++bin) {
    if (bin != 13) largest_other = std::max(largest_other, dft_magnitude(x, bin, 1000.0));
  }
  EXPECT_NEAR(2.0 * dft_magnitude(x, 13.0, 1000.0) / 1000.0, 0.5, 1e-12);
  EXPECT_LT(largest_other, 1e-9);
  EXPECT_EQ(run_axis(vibration, 1000, 1).cwiseAbs().maxCoeff(), 0.0);  // nothing on y
  EXPECT_EQ(vibration.describe(), "vibration x 13 Hz 0.5 lambda/D");
}

TEST(Vibration, OffBinFrequencyAndAmplitudeByFit) {
  const double f0 = 37.3;
  Vibration vibration({.axis = 1, .frequency_hz = f0, .amplitude = 0.8, .phase_rad = {}});
  Rng rng = RandomStreams(2).stream("disturbance");
  vibration.reset(rng, 2000, 1000.0);
  const Eigen::VectorXd y = run_axis(vibration, 2000, 1);

  // Frequency: peak of the DFT on a 0.01 Hz grid.
  double best_f = 0.0;
  double best = -1.0;
  for (double f = 30.0; f <= 45.0; f += 0.01) {
    const double m = dft_magnitude(y, f, 1000.0);
    if (m > best) {
      best = m;
      best_f = f;
    }
  }
  EXPECT_NEAR(best_f, f0, 0.011);

  // Amplitude and phase: least squares of y = A sin(w k) + B cos(w k) at the fitted frequency.
  Eigen::MatrixXd design(y.size(), 2);
  for (Eigen::Index k = 0; k < y.size(); ++k) {
    design(k, 0) = std::sin(kTwoPi * f0 * k / 1000.0);
    design(k, 1) = std::cos(kTwoPi * f0 * k / 1000.0);
  }
  const Eigen::Vector2d ab = design.colPivHouseholderQr().solve(y);
  EXPECT_NEAR(ab.norm(), 0.8, 1e-12);
  EXPECT_NEAR(std::atan2(ab(1), ab(0)), std::remainder(vibration.phase_rad(), kTwoPi), 1e-12);
}

TEST(Vibration, RandomPhasePerResetIsReproducibleAndUniform) {
  Vibration vibration({.axis = 0, .frequency_hz = 5.0, .amplitude = 1.0, .phase_rad = {}});
  const RandomStreams streams(42);
  std::set<double> phases;
  double sum = 0.0;
  double sum_sin = 0.0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    Rng rng = streams.stream("disturbance", static_cast<std::uint64_t>(i));
    vibration.reset(rng, 100, 1000.0);
    const double phase = vibration.phase_rad();
    ASSERT_GE(phase, 0.0);
    ASSERT_LT(phase, kTwoPi);
    phases.insert(phase);
    sum += phase;
    sum_sin += std::sin(phase);
  }
  EXPECT_EQ(phases.size(), static_cast<std::size_t>(n));
  EXPECT_NEAR(sum / n, std::numbers::pi, 0.1);  // U[0, 2 pi): mean pi, standard error 0.03
  EXPECT_NEAR(sum_sin / n, 0.0, 0.05);

  Rng a = streams.stream("disturbance", 7);
  Rng b = streams.stream("disturbance", 7);
  vibration.reset(a, 100, 1000.0);
  const double first = vibration.phase_rad();
  vibration.reset(b, 100, 1000.0);
  EXPECT_EQ(vibration.phase_rad(), first);
}

TEST(Vibration, RejectsBadParameters) {
  EXPECT_THROW(Vibration({.axis = 2, .frequency_hz = 1.0, .amplitude = 1.0, .phase_rad = {}}), Error);
  EXPECT_THROW(Vibration({.axis = 0, .frequency_hz = -1.0, .amplitude = 1.0, .phase_rad = {}}), Error);
  Vibration vibration({});
  Rng rng(1);
  EXPECT_THROW(vibration.reset(rng, 10, 0.0), Error);
}

VaryingVibrationParams varying_params() {
  return {.axis = 1,
          .amplitude_min = 0.2,
          .amplitude_max = 1.0,
          .frequency_min_hz = 0.5,
          .frequency_max_hz = 1.8,
          .redraw_every = 500};
}

TEST(VaryingVibration, RedrawsExactlyAtMultiplesOfK) {
  const auto params = varying_params();
  VaryingVibration source(params);
  Rng rng = RandomStreams(5).stream("disturbance", 0);
  source.reset(rng, 5000, 1000.0);
  double amplitude = source.amplitude();
  double frequency = source.frequency_hz();
  double phase = source.phase_rad();
  int redraws = 0;
  Eigen::VectorXd out(2);
  for (std::size_t k = 0; k < 5000; ++k) {
    out.setZero();
    source.add_to(k, out);
    const bool changed =
        source.amplitude() != amplitude || source.frequency_hz() != frequency || source.phase_rad() != phase;
    const bool boundary = k > 0 && k % 500 == 0;
    ASSERT_EQ(changed, boundary) << "k = " << k;
    if (boundary) {
      ++redraws;
      // All three are fresh draws.
      EXPECT_NE(source.amplitude(), amplitude);
      EXPECT_NE(source.frequency_hz(), frequency);
      EXPECT_NE(source.phase_rad(), phase);
    }
    amplitude = source.amplitude();
    frequency = source.frequency_hz();
    phase = source.phase_rad();
    ASSERT_GE(amplitude, params.amplitude_min);
    ASSERT_LE(amplitude, params.amplitude_max);
    ASSERT_GE(frequency, params.frequency_min_hz);
    ASSERT_LE(frequency, params.frequency_max_hz);
    ASSERT_GE(phase, 0.0);
    ASSERT_LT(phase, kTwoPi);
    const double t = static_cast<double>(k % 500) / 1000.0;
    ASSERT_NEAR(out(1), amplitude * std::sin(kTwoPi * frequency * t + phase), 1e-12);
    ASSERT_LE(std::abs(out(1)), amplitude);
    ASSERT_EQ(out(0), 0.0);
  }
  EXPECT_EQ(redraws, 9);
}

TEST(VaryingVibration, ValueDependsOnlyOnFrameEvenWhenKJumps) {
  const auto params = varying_params();
  VaryingVibration sequential(params);
  VaryingVibration jumping(params);
  Rng a = RandomStreams(9).stream("disturbance", 3);
  Rng b = RandomStreams(9).stream("disturbance", 3);
  sequential.reset(a, 4000, 1000.0);
  jumping.reset(b, 4000, 1000.0);
  const Eigen::VectorXd reference = run_axis(sequential, 4000, 1);
  Eigen::VectorXd out(2);
  for (std::size_t k : {3999u, 0u, 2500u, 1234u, 501u, 499u, 500u, 3000u, 2999u, 7u}) {
    out.setZero();
    jumping.add_to(k, out);
    EXPECT_EQ(out(1), reference(static_cast<Eigen::Index>(k))) << "k = " << k;
  }
}

TEST(VaryingVibration, DrawsAreUniformOverTheRanges) {
  auto params = varying_params();
  params.redraw_every = 1;
  VaryingVibration source(params);
  Rng rng = RandomStreams(3).stream("disturbance");
  source.reset(rng, 10000, 1000.0);
  Eigen::VectorXd out(2);
  double sum_a = 0.0;
  double sum_f = 0.0;
  double min_a = 1e9;
  double max_a = -1e9;
  const int n = 10000;
  for (int k = 0; k < n; ++k) {
    source.add_to(static_cast<std::size_t>(k), out);
    sum_a += source.amplitude();
    sum_f += source.frequency_hz();
    min_a = std::min(min_a, source.amplitude());
    max_a = std::max(max_a, source.amplitude());
  }
  // Means of U[a, b] are (a + b) / 2 (standard errors 0.0023 and 0.0038 here).
  EXPECT_NEAR(sum_a / n, 0.6, 0.012);
  EXPECT_NEAR(sum_f / n, 1.15, 0.02);
  EXPECT_LT(min_a, 0.21);
  EXPECT_GT(max_a, 0.99);

  // Another stream gives other draws; the same stream the same ones.
  Rng other = RandomStreams(4).stream("disturbance");
  source.reset(other, 10000, 1000.0);
  const double other_amplitude = source.amplitude();
  Rng again = RandomStreams(3).stream("disturbance");
  VaryingVibration copy(params);
  copy.reset(again, 10000, 1000.0);
  Rng first = RandomStreams(3).stream("disturbance");
  source.reset(first, 10000, 1000.0);
  EXPECT_EQ(copy.amplitude(), source.amplitude());
  EXPECT_NE(other_amplitude, source.amplitude());
}

TEST(VaryingVibration, RejectsBadParameters) {
  auto params = varying_params();
  params.redraw_every = 0;
  EXPECT_THROW(VaryingVibration{params}, Error);
  params = varying_params();
  params.amplitude_min = 2.0;
  EXPECT_THROW(VaryingVibration{params}, Error);
  params = varying_params();
  params.frequency_min_hz = -1.0;
  EXPECT_THROW(VaryingVibration{params}, Error);
}

}  // namespace
}  // namespace aorl::disturbance
