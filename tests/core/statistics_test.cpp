// Analytic checks of the residual statistics: RMS, Welch PSD (peak, Parseval, white-noise level, an independent
// direct-DFT reference of scipy's formula) and the integrator's rejection and stability limit.

#include "aorl/core/statistics.hpp"

#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>
#include <unsupported/Eigen/Polynomials>

#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"

namespace aorl::stats {
namespace {

constexpr double kPi = std::numbers::pi;

Eigen::VectorXd sinusoid(Eigen::Index n, double amplitude, double frequency_hz, double rate_hz, double phase) {
  Eigen::VectorXd x(n);
  for (Eigen::Index k = 0; k < n; ++k) x(k) = amplitude * std::sin(2.0 * kPi * frequency_hz * k / rate_hz + phase);
  return x;
}

Eigen::VectorXd white_noise(Eigen::Index n, double sigma, std::uint64_t seed) {
  Rng rng = RandomStreams(seed).stream("test_noise");
  Eigen::VectorXd x(n);
  for (Eigen::Index k = 0; k < n; ++k) x(k) = sigma * standard_normal(rng);
  return x;
}

double variance(const Eigen::VectorXd& x) { return (x.array() - x.mean()).square().mean(); }

double integral(const Psd& psd, Eigen::Index column) {
  const double df = psd.frequency_hz(1) - psd.frequency_hz(0);
  return psd.power.col(column).sum() * df;
}

TEST(Rms, AboutZeroPerAxisAndTotal) {
  Eigen::MatrixXd series(4, 2);
  series << 1, 2, -1, 2, 1, 2, -1, 2;  // x: +-1 (mean 0), y: a static offset of 2
  const Rms r = rms(series);
  EXPECT_DOUBLE_EQ(r.per_axis(0), 1.0);
  EXPECT_DOUBLE_EQ(r.per_axis(1), 2.0);
  EXPECT_DOUBLE_EQ(r.total, std::sqrt(5.0));
  EXPECT_THROW(rms(Eigen::MatrixXd(0, 2)), Error);
}

TEST(WelchPsd, SinusoidPeakAndParseval) {
  const double rate = 1000.0;
  const double amplitude = 0.7;
  for (double f0 : {13.0, 50.0, 123.4, 401.7}) {
    const Eigen::VectorXd x = sinusoid(16384, amplitude, f0, rate, 0.3);
    const Psd psd = welch_psd(x, rate);
    ASSERT_EQ(psd.frequency_hz.size(), 513);
    const double df = psd.frequency_hz(1);
    EXPECT_DOUBLE_EQ(df, rate / 1024.0);
    EXPECT_DOUBLE_EQ(psd.frequency_hz(512), rate / 2.0);
    Eigen::Index peak = 0;
    psd.power.col(0).maxCoeff(&peak);
    EXPECT_LE(std::abs(psd.frequency_hz(peak) - f0), df) << f0;
    const double ratio = integral(psd, 0) / (amplitude * amplitude / 2.0);
    EXPECT_NEAR(ratio, 1.0, 0.01) << f0;
    const double ratio_sample = integral(psd, 0) / variance(x);
    EXPECT_NEAR(ratio_sample, 1.0, 0.01) << f0;
    std::printf("sinusoid %.1f Hz: peak at %.3f Hz, Parseval ratio %.6f (to a^2/2), %.6f (to the sample variance)\n",
                f0, psd.frequency_hz(peak), ratio, ratio_sample);
  }
}

TEST(WelchPsd, WhiteNoiseIsFlatAtTwoSigmaSquaredOverRate) {
  const double rate = 2000.0;
  const double sigma = 1.5;
  const Eigen::VectorXd x = white_noise(1 << 17, sigma, 7);
  const Psd psd = welch_psd(x, rate, 512);
  ASSERT_EQ(psd.power.rows(), 257);
  const double expected = 2.0 * sigma * sigma / rate;
  // Interior bins (DC is removed by the detrend, Nyquist is not doubled).
  const auto interior = psd.power.col(0).segment(1, 255);
  EXPECT_NEAR(interior.mean() / expected, 1.0, 0.02);
  EXPECT_NEAR(interior.head(127).mean() / interior.tail(128).mean(), 1.0, 0.04);  // flat
  EXPECT_LT(interior.maxCoeff() / expected, 1.5);
  EXPECT_GT(interior.minCoeff() / expected, 0.6);
  EXPECT_NEAR(psd.power(256, 0) / (expected / 2.0), 1.0, 0.5);
  EXPECT_NEAR(integral(psd, 0) / variance(x), 1.0, 0.01);
  EXPECT_NEAR(integral(psd, 0) / (sigma * sigma), 1.0, 0.01);
  std::printf("white noise: mean level / (2 sigma^2 / fs) = %.7f, low/high half = %.7f, Parseval ratio %.6f\n",
              interior.mean() / expected, interior.head(127).mean() / interior.tail(128).mean(),
              integral(psd, 0) / variance(x));
}

// scipy.signal.welch(x, fs, nperseg=L) written out with a direct DFT: periodic Hann, constant detrend, density.
Eigen::VectorXd reference_welch(const Eigen::VectorXd& x, double fs, int length) {
  const int step = length - length / 2;
  const int segments = static_cast<int>((x.size() - length) / step + 1);
  Eigen::VectorXd w(length);
  for (int i = 0; i < length; ++i) w(i) = 0.5 - 0.5 * std::cos(2.0 * kPi * i / length);
  Eigen::VectorXd p = Eigen::VectorXd::Zero(length / 2 + 1);
  for (int s = 0; s < segments; ++s) {
    Eigen::VectorXd seg = x.segment(s * step, length);
    seg.array() -= seg.mean();
    seg.array() *= w.array();
    for (int j = 0; j <= length / 2; ++j) {
      std::complex<double> sum = 0.0;
      for (int i = 0; i < length; ++i) sum += seg(i) * std::polar(1.0, -2.0 * kPi * j * i / length);
      const double factor = (j == 0 || (length % 2 == 0 && j == length / 2)) ? 1.0 : 2.0;
      p(j) += factor * std::norm(sum) / (fs * w.squaredNorm());
    }
  }
  return p / segments;
}

TEST(WelchPsd, MatchesDirectDftOfScipyFormula) {
  const Eigen::VectorXd noise = white_noise(1000, 1.0, 3);
  for (int length : {64, 100, 63, 90}) {
    Eigen::MatrixXd two(1000, 2);
    two.col(0) = noise + sinusoid(1000, 2.0, 37.0, 500.0, 1.0);
    two.col(1) = noise.reverse();
    const Psd psd = welch_psd(two, 500.0, length);
    for (int c = 0; c < 2; ++c) {
      const Eigen::VectorXd reference = reference_welch(two.col(c), 500.0, length);
      ASSERT_EQ(psd.power.rows(), reference.size());
      EXPECT_LT((psd.power.col(c) - reference).cwiseAbs().maxCoeff(), 1e-12 * reference.maxCoeff()) << length;
    }
  }
}

// Values computed once with scipy 1.10.1: scipy.signal.welch(x, fs=500, nperseg=L) for
// x_k = 2 sin(2 pi 37.3 k / 500 + 1) + 0.3 cos(0.01 k^2) + 1e-4 k, k = 0 .. 999.
TEST(WelchPsd, MatchesScipyValues) {
  Eigen::VectorXd x(1000);
  for (int k = 0; k < 1000; ++k) {
    x(k) = 2.0 * std::sin(2.0 * kPi * 37.3 * k / 500.0 + 1.0) + 0.3 * std::cos(0.01 * k * k) + 1e-4 * k;
  }
  struct Case {
    int length;
    std::vector<std::pair<int, double>> bins;
  };
  const std::vector<Case> cases = {
      {100, {{0, 0.0005142665811574569}, {1, 0.00036298210864843506}, {7, 0.20101455512886807},
             {20, 0.00017038113547936866}, {50, 5.552774355253616e-05}}},
      {63, {{0, 0.0006146097366018434}, {1, 0.0003502288121294661}, {7, 0.000360111059564072},
            {20, 0.00017630279249860925}, {31, 9.894414054402854e-05}}},
  };
  for (const auto& c : cases) {
    const Psd psd = welch_psd(x, 500.0, c.length);
    ASSERT_EQ(psd.power.rows(), c.length / 2 + 1);
    for (const auto& [bin, value] : c.bins) {
      EXPECT_NEAR(psd.power(bin, 0) / value, 1.0, 1e-9) << "L = " << c.length << ", bin " << bin;
      EXPECT_NEAR(psd.frequency_hz(bin), bin * 500.0 / c.length, 1e-12);
    }
  }
}

TEST(WelchPsd, DefaultSegmentAndErrors) {
  const Eigen::VectorXd x = white_noise(300, 1.0, 1);
  EXPECT_EQ(welch_psd(x, 100.0).frequency_hz.size(), 151);  // one segment of the whole series
  EXPECT_EQ(welch_psd(white_noise(5000, 1.0, 1), 100.0).frequency_hz.size(), 513);
  EXPECT_THROW(welch_psd(x, 100.0, 301), Error);
  EXPECT_THROW(welch_psd(x, 0.0), Error);
  EXPECT_THROW(welch_psd(Eigen::VectorXd(1), 100.0), Error);
}

TEST(Integrator, GainLimitClosedForms) {
  EXPECT_NEAR(integrator_gain_limit(1), 2.0, 1e-15);
  EXPECT_NEAR(integrator_gain_limit(2), 1.0, 1e-15);
  EXPECT_NEAR(integrator_gain_limit(3), 0.618034, 1e-6);
  EXPECT_NEAR(integrator_gain_limit(3), 2.0 * std::sin(kPi / 10.0), 1e-15);
  EXPECT_NEAR(integrator_gain_limit(3), (std::sqrt(5.0) - 1.0) / 2.0, 1e-15);  // 2 sin 18 deg = golden ratio - 1
  EXPECT_THROW(integrator_gain_limit(0), Error);
}

TEST(Integrator, RejectionLimits) {
  const double rate = 1000.0;
  for (int lag : {1, 2, 3, 4}) {
    for (double g : {0.1, 0.4}) {
      EXPECT_LT(std::abs(integrator_rejection(1e-6, g, lag, rate)), 1e-7);
      EXPECT_LT(std::abs(integrator_rejection(0.01, g, lag, rate)), std::abs(integrator_rejection(0.1, g, lag, rate)));
      // At Nyquist z = -1: E = 2 / (2 + g (-1)^lag).
      const double nyquist = 2.0 / (2.0 + g * (lag % 2 == 0 ? 1.0 : -1.0));
      const std::complex<double> e = integrator_rejection(rate / 2.0, g, lag, rate);
      EXPECT_NEAR(e.real(), nyquist, 1e-12);
      EXPECT_NEAR(e.imag(), 0.0, 1e-12);
    }
  }
  // Low-frequency slope: |E| ~ 2 pi f / (g rate).
  EXPECT_NEAR(std::abs(integrator_rejection(0.1, 0.5, 2, rate)) / (2.0 * kPi * 0.1 / (0.5 * rate)), 1.0, 1e-3);
}

// Largest root modulus of z^{lag-1} (z - 1) + g.
double largest_pole(double g, int lag) {
  Eigen::VectorXd coefficients = Eigen::VectorXd::Zero(lag + 1);  // increasing powers
  coefficients(0) += g;
  coefficients(lag - 1) += -1.0;
  coefficients(lag) += 1.0;
  Eigen::PolynomialSolver<double, Eigen::Dynamic> solver(coefficients);
  return solver.roots().cwiseAbs().maxCoeff();
}

TEST(Integrator, GainLimitIsTheClosedLoopStabilityBoundary) {
  for (int lag = 1; lag <= 6; ++lag) {
    const double limit = integrator_gain_limit(lag);
    EXPECT_LT(largest_pole(limit * (1.0 - 1e-6), lag), 1.0) << lag;
    EXPECT_GT(largest_pole(limit * (1.0 + 1e-6), lag), 1.0) << lag;
    EXPECT_NEAR(largest_pole(limit, lag), 1.0, 1e-9) << lag;
  }
}

}  // namespace
}  // namespace aorl::stats
