// The temporal power law: spectral slope, the f_min cut, exact RMS, reproducibility and periodicity.

#include <cmath>
#include <complex>
#include <cstdio>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>
#include <unsupported/Eigen/FFT>

#include "aorl/core/error.hpp"
#include "aorl/disturbance/sources.hpp"

namespace aorl::disturbance {
namespace {

// |FFT|^2 of each bin 0 .. n/2 of a real series.
Eigen::VectorXd periodogram(const Eigen::VectorXd& x) {
  Eigen::FFT<double> fft;
  fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);
  std::vector<double> in(x.data(), x.data() + x.size());
  std::vector<std::complex<double>> out;
  fft.fwd(out, in);
  Eigen::VectorXd p(static_cast<Eigen::Index>(out.size()));
  for (std::size_t j = 0; j < out.size(); ++j) p(static_cast<Eigen::Index>(j)) = std::norm(out[j]);
  return p;
}

double rms_about_zero(const Eigen::VectorXd& x) { return std::sqrt(x.squaredNorm() / static_cast<double>(x.size())); }

// Least-squares slope of log P against log f over lo <= f <= hi.
double log_log_slope(const Eigen::VectorXd& power, double df, double lo, double hi) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int m = 0;
  for (Eigen::Index j = 1; j < power.size(); ++j) {
    const double f = static_cast<double>(j) * df;
    if (f < lo || f > hi) continue;
    const double lx = std::log(f);
    const double ly = std::log(power(j));
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
    ++m;
  }
  return (m * sxy - sx * sy) / (m * sxx - sx * sx);
}

// The periodogram averaged over `realizations` episodes and both axes.
Eigen::VectorXd mean_periodogram(const PowerLawParams& params, int realizations, std::size_t n, double rate) {
  PowerLaw source(params);
  const RandomStreams streams(2024);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n / 2 + 1));
  for (int i = 0; i < realizations; ++i) {
    Rng rng = streams.stream("disturbance", static_cast<std::uint64_t>(i));
    source.reset(rng, n, rate);
    for (Eigen::Index c = 0; c < source.series().cols(); ++c) sum += periodogram(source.series().col(c));
  }
  return sum / (realizations * static_cast<double>(params.axes.size()));
}

TEST(PowerLaw, SpectralSlopeIsTheIndex) {
  const double rate = 1000.0;
  const std::size_t n = 4096;
  for (double index : {-8.0 / 3.0, -1.0}) {
    const PowerLawParams params{.index = index, .f_min_hz = 2.0, .rms = 0.3, .axes = {0, 1}};
    const Eigen::VectorXd power = mean_periodogram(params, 32, n, rate);  // 32 episodes x 2 axes = 64 realizations
    const double slope = log_log_slope(power, rate / n, 5.0, 200.0);
    EXPECT_NEAR(slope, index, 0.1);
    RecordProperty(fmt::format("slope_for_index_{:.4f}", index), fmt::format("{:.4f}", slope));
    std::printf("power law index %.4f: fitted slope %.4f (5-200 Hz, 64 realizations of 4096 at 1 kHz)\n", index,
                slope);
  }
}

TEST(PowerLaw, NothingBelowFminOrAtDc) {
  const double rate = 1000.0;
  const std::size_t n = 4096;
  const PowerLawParams params{.index = -8.0 / 3.0, .f_min_hz = 2.0, .rms = 1.0, .axes = {0, 1}};
  const Eigen::VectorXd power = mean_periodogram(params, 8, n, rate);
  const double peak = power.maxCoeff();
  const double df = rate / n;
  double worst = 0.0;
  for (Eigen::Index j = 0; static_cast<double>(j) * df < 2.0; ++j) worst = std::max(worst, power(j) / peak);
  EXPECT_LT(worst, 1e-20);
  // The first bin at or above f_min carries power.
  EXPECT_GT(power(static_cast<Eigen::Index>(std::ceil(2.0 / df))) / peak, 1e-3);
  std::printf("largest relative power below f_min: %.3g\n", worst);
}

TEST(PowerLaw, RmsIsExactAndMeanIsZero) {
  for (std::size_t n : {4096u, 1001u, 6000u}) {
    for (double rms : {1e-3, 0.37, 2.0}) {
      PowerLaw source({.index = -8.0 / 3.0, .f_min_hz = 2.0, .rms = rms, .axes = {0, 1}});
      Rng rng = RandomStreams(n).stream("disturbance");
      source.reset(rng, n, 1000.0);
      ASSERT_EQ(source.series().rows(), static_cast<Eigen::Index>(n));
      ASSERT_EQ(source.series().cols(), 2);
      for (Eigen::Index c = 0; c < 2; ++c) {
        EXPECT_NEAR(rms_about_zero(source.series().col(c)), rms, 1e-12 * std::max(1.0, rms));
        EXPECT_NEAR(source.series().col(c).mean(), 0.0, 1e-12 * rms);
      }
      // The two axes are independent realizations.
      const double correlation = source.series().col(0).dot(source.series().col(1)) / (n * rms * rms);
      EXPECT_LT(std::abs(correlation), 0.9);
    }
  }
}

TEST(PowerLaw, SameStreamIsBitIdenticalOtherIndexDiffers) {
  const PowerLawParams params{.index = -8.0 / 3.0, .f_min_hz = 2.0, .rms = 0.5, .axes = {0, 1}};
  PowerLaw a(params);
  PowerLaw b(params);
  const RandomStreams streams(77);
  Rng ra = streams.stream("disturbance", 1);
  Rng rb = streams.stream("disturbance", 1);
  a.reset(ra, 2048, 1000.0);
  b.reset(rb, 2048, 1000.0);
  EXPECT_EQ(std::memcmp(a.series().data(), b.series().data(), sizeof(double) * a.series().size()), 0);
  Rng rc = streams.stream("disturbance", 2);
  b.reset(rc, 2048, 1000.0);
  EXPECT_GT((a.series() - b.series()).cwiseAbs().maxCoeff(), 0.1);
}

TEST(PowerLaw, PeriodicAddToOnSelectedAxes) {
  PowerLaw source({.index = -2.0, .f_min_hz = 1.0, .rms = 1.0, .axes = {1}});
  Rng rng = RandomStreams(3).stream("disturbance");
  source.reset(rng, 1000, 500.0);
  Eigen::VectorXd out(2);
  for (std::size_t k : {0u, 1u, 999u}) {
    out << 0.25, -0.5;
    source.add_to(k, out);
    EXPECT_EQ(out(0), 0.25);
    EXPECT_EQ(out(1), -0.5 + source.series()(static_cast<Eigen::Index>(k), 0));
    Eigen::VectorXd wrapped = Eigen::VectorXd::Zero(2);
    source.add_to(k + 3000, wrapped);
    EXPECT_EQ(wrapped(1), source.series()(static_cast<Eigen::Index>(k), 0));
  }
}

TEST(PowerLaw, FminRemovesOnlyTheBinsBelowIt) {
  // The same stream with another f_min gives, above the higher f_min, a scaled copy of the same Fourier amplitudes.
  PowerLaw low({.index = -8.0 / 3.0, .f_min_hz = 2.0, .rms = 1.0, .axes = {0}});
  PowerLaw high({.index = -8.0 / 3.0, .f_min_hz = 10.0, .rms = 1.0, .axes = {0}});
  Rng a = RandomStreams(8).stream("disturbance");
  Rng b = RandomStreams(8).stream("disturbance");
  low.reset(a, 2000, 1000.0);
  high.reset(b, 2000, 1000.0);
  const Eigen::VectorXd pl = periodogram(low.series().col(0));
  const Eigen::VectorXd ph = periodogram(high.series().col(0));
  const double ratio = ph(20) / pl(20);  // 10 Hz
  for (Eigen::Index j = 20; j < pl.size(); ++j) EXPECT_NEAR(ph(j) / pl(j), ratio, 1e-9 * ratio);
  EXPECT_GT(ratio, 1.0);
}

TEST(PowerLaw, RejectsImpossibleSpectra) {
  PowerLaw source({.index = -8.0 / 3.0, .f_min_hz = 600.0, .rms = 1.0, .axes = {0}});
  Rng rng(1);
  EXPECT_THROW(source.reset(rng, 1000, 1000.0), Error);  // f_min above Nyquist
  PowerLaw ok({});
  EXPECT_THROW(ok.reset(rng, 1, 1000.0), Error);
  EXPECT_THROW(PowerLaw({.index = -1.0, .f_min_hz = 1.0, .rms = -1.0, .axes = {0}}), Error);
  EXPECT_THROW(PowerLaw({.index = -1.0, .f_min_hz = 1.0, .rms = 1.0, .axes = {3}}), Error);
}

}  // namespace
}  // namespace aorl::disturbance
