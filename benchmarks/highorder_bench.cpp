// One frame of the high-order closed loop on the `highorder` preset (64 x 64 pupil, 16 x 16 Shack-Hartmann with 8 x 8
// pixels per lenslet, 17 x 17 actuators, one frozen-flow layer, 1.6 um science camera with a perfect coronagraph on
// a 40 x 40 focal grid), whole and stage by stage. hcipy v0.7.0 on this machine kind: ~3.5-3.8 ms for the layer's
// evolve_until at 128 x 128, 0.65-1.1 ms for a Shack-Hartmann frame, ~1.5 ms for a coronagraphic image
// (tests/data/hcipy-highorder/README.md, "Timing").

#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "aorl/config/scenario.hpp"
#include "aorl/control/modal.hpp"
#include "aorl/disturbance/phase_screen.hpp"
#include "aorl/loop/highorder_env.hpp"
#include "aorl/optics/aperture.hpp"
#include "aorl/optics/deformable_mirror.hpp"
#include "aorl/optics/science_camera.hpp"
#include "aorl/optics/shack_hartmann.hpp"

namespace {

aorl::config::Scenario preset(std::vector<std::string> overrides = {}) {
  overrides.push_back("loop.episode_length=100000000");
  return aorl::config::load_scenario("highorder", overrides);
}

// The whole frame: the modal integrator's command from o_t, then step(): atmosphere, mirror, sensor (with photon and
// read noise when asked), the science images every science.every_frames frames.
void BM_ClosedLoopFrame(benchmark::State& state, std::vector<std::string> overrides) {
  aorl::loop::HighOrderEnvironment env(preset(overrides));
  aorl::control::ModalIntegrator integrator(aorl::control::ModalBasis(env.interaction_matrix(), 0.05),
                                            Eigen::VectorXd::Constant(1, 0.3), 0.01);
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(env.action_size()), action(env.action_size());
  env.reset(1);
  for (auto _ : state) {
    integrator.act(env.current().observation, previous, action);
    previous = env.step(action).applied;
    benchmark::DoNotOptimize(previous.data());
  }
  state.counters["residual_nm"] = env.residual_rms_nm();
}
BENCHMARK_CAPTURE(BM_ClosedLoopFrame, science_every_frame, std::vector<std::string>{})->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ClosedLoopFrame, science_every_10, std::vector<std::string>{"science.every_frames=10"})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ClosedLoopFrame, photon_noise, std::vector<std::string>{"wfs.photons_per_frame=1e6",
                                                                             "wfs.read_noise_e=1.0"})
    ->Unit(benchmark::kMicrosecond);

// Stage by stage, on the preset's sizes.
void BM_Atmosphere(benchmark::State& state) {
  const auto s = preset();
  const int n = s.telescope->pupil_samples;
  aorl::disturbance::Atmosphere atmosphere(n, s.telescope->diameter_m / n, s.atmosphere->r0_m,
                                           s.atmosphere->outer_scale_m, s.atmosphere->layer, 1.0 / s.loop.rate_hz);
  atmosphere.reset(1);
  Eigen::VectorXd phase(n * n);
  std::int64_t frame = 0;
  for (auto _ : state) {
    atmosphere.phase(++frame, phase);
    benchmark::DoNotOptimize(phase.data());
  }
}
BENCHMARK(BM_Atmosphere)->Unit(benchmark::kMicrosecond);

void BM_MirrorSurface(benchmark::State& state) {
  const auto s = preset();
  const int n = s.telescope->pupil_samples, k = s.dm->actuators_across;
  aorl::optics::DeformableMirrorParams p;
  p.actuators_across = k;
  p.pitch_m = s.telescope->diameter_m / (k - 1);
  aorl::optics::DeformableMirror dm(p, n, s.telescope->diameter_m);
  const Eigen::VectorXd commands = Eigen::VectorXd::Constant(k * k, 1e-8);
  Eigen::VectorXd surface(n * n);
  for (auto _ : state) {
    dm.surface(commands, surface);
    benchmark::DoNotOptimize(surface.data());
  }
}
BENCHMARK(BM_MirrorSurface)->Unit(benchmark::kMicrosecond);

void BM_ShackHartmann(benchmark::State& state) {
  const auto s = preset();
  const int n = s.telescope->pupil_samples;
  aorl::optics::ShackHartmann sensor(s.wfs->sensor, aorl::optics::telescope_aperture(*s.telescope), n);
  aorl::disturbance::Atmosphere atmosphere(n, s.telescope->diameter_m / n, s.atmosphere->r0_m,
                                           s.atmosphere->outer_scale_m, s.atmosphere->layer, 1e-3);
  atmosphere.reset(1);
  Eigen::VectorXd phase(n * n), slopes(sensor.slopes_size()), noise_free(sensor.slopes_size());
  atmosphere.phase(0, phase);
  phase *= 0.05;  // a corrected residual of about 0.3 rad at 0.7 um
  for (auto _ : state) {
    sensor.measure(phase, nullptr, slopes, &noise_free);
    benchmark::DoNotOptimize(slopes.data());
  }
}
BENCHMARK(BM_ShackHartmann)->Unit(benchmark::kMicrosecond);

void BM_Reconstruction(benchmark::State& state) {
  aorl::loop::HighOrderEnvironment env(preset());
  aorl::control::ModalIntegrator integrator(aorl::control::ModalBasis(env.interaction_matrix(), 0.05),
                                            Eigen::VectorXd::Constant(1, 0.3));
  const Eigen::VectorXd observation = env.reset(1);
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(env.action_size()), action(env.action_size());
  for (auto _ : state) {
    integrator.act(observation, previous, action);
    benchmark::DoNotOptimize(action.data());
  }
}
BENCHMARK(BM_Reconstruction)->Unit(benchmark::kMicrosecond);

void BM_ScienceImages(benchmark::State& state) {
  const auto s = preset();
  const int n = s.telescope->pupil_samples;
  aorl::optics::ScienceCamera camera(s.science->camera, aorl::optics::telescope_aperture(*s.telescope), n,
                                     s.telescope->diameter_m);
  const Eigen::VectorXd phase = Eigen::VectorXd::Constant(n * n, 0.1);
  Eigen::MatrixXd psf, coronagraph;
  for (auto _ : state) {
    benchmark::DoNotOptimize(camera.observe(phase, psf, &coronagraph));
  }
}
BENCHMARK(BM_ScienceImages)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
