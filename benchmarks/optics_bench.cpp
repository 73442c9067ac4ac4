// Tip/tilt imaging speed: one loop step of the sensor model (tilt + Fraunhofer propagation + centre of gravity) for the
// configurations timed with hcipy in tests/data/hcipy/timing_openblas_1thread.csv, and the general complex matrix
// Fourier transform path for comparison.

#include <benchmark/benchmark.h>

#include <cmath>
#include <complex>
#include <numbers>

#include <Eigen/Core>

#include "aorl/optics/mft.hpp"
#include "aorl/optics/tiptilt_imager.hpp"

namespace {

aorl::optics::OpticsParams params_for(const benchmark::State& state) {
  aorl::optics::OpticsParams p;
  p.pupil_samples = static_cast<int>(state.range(0));
  p.focal_q = static_cast<int>(state.range(1));
  p.focal_num_airy = static_cast<double>(state.range(2));
  return p;
}

// The hcipy timing used the tilt (1.0, 0.5) lambda/D; a small drift keeps the compiler from hoisting anything.
void BM_TiltPropagateCog(benchmark::State& state) {
  aorl::optics::TipTiltImager imager(params_for(state));
  double drift = 0.0;
  for (auto _ : state) {
    const Eigen::Vector2d cog = imager.centre_of_gravity(1.0 + drift, 0.5 - drift);
    benchmark::DoNotOptimize(cog);
    drift = drift > 1e-3 ? 0.0 : drift + 1e-9;
  }
  state.counters["focal_px"] = imager.focal_pixels();
  state.counters["steps_K"] = imager.staircase_steps();
}

// Same step through the general complex MFT of the tilted pupil field (what hcipy does).
void BM_GeneralMftTiltPropagateCog(benchmark::State& state) {
  using namespace aorl::optics;
  const OpticsParams p = params_for(state);
  const Eigen::VectorXd x = pupil_axis(p.pupil_samples, p.diameter_m);
  const Eigen::MatrixXd aperture = circular_aperture(x, p.diameter_m);
  const double resolution = p.wavelength_m / p.diameter_m;
  const Eigen::VectorXd u = focal_axis(p.focal_q, p.focal_num_airy, resolution);
  FraunhoferPropagator prop(x, p.diameter_m / p.pupil_samples, u, resolution / p.focal_q, p.wavelength_m, 1.0);
  Eigen::MatrixXcd field(x.size(), x.size());
  Eigen::MatrixXd image(u.size(), u.size());
  for (auto _ : state) {
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      for (Eigen::Index j = 0; j < x.size(); ++j) {
        field(j, i) = aperture(j, i) * std::polar(1.0, 2.0 * std::numbers::pi * (1.0 * x[i] + 0.5 * x[j]));
      }
    }
    prop.power(field, image);
    const double total = image.sum();
    const double cx = image.colwise().sum().dot(u.transpose()) / total / resolution;
    const double cy = image.rowwise().sum().dot(u) / total / resolution;
    benchmark::DoNotOptimize(cx);
    benchmark::DoNotOptimize(cy);
  }
}

void configurations(benchmark::internal::Benchmark* b) {
  b->ArgNames({"N", "q", "na"});
  for (const int n : {64, 128, 256}) {
    for (const int q : {2, 3, 4}) {
      for (const int na : {8, 12, 16}) b->Args({n, q, na});
    }
  }
}

}  // namespace

BENCHMARK(BM_TiltPropagateCog)->Apply(configurations)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_GeneralMftTiltPropagateCog)
    ->ArgNames({"N", "q", "na"})
    ->Args({64, 2, 8})
    ->Args({64, 4, 16})
    ->Args({128, 3, 12})
    ->Args({256, 4, 16})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
