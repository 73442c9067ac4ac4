#include "aorl/analysis/highorder_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/io/files.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace aorl::analysis {

std::size_t highorder_settle_frames(std::size_t frames, double rate_hz) {
  return std::min(static_cast<std::size_t>(std::llround(0.2 * rate_hz)), frames / 10);
}

HighOrderRun run_highorder(loop::HighOrderEnvironment& env, control::Controller& controller,
                           const control::ModalBasis& basis, std::uint64_t seed, std::size_t frames,
                           std::size_t settle_frames, const std::function<void(std::size_t)>& progress) {
  if (settle_frames >= frames)
    fail("high-order run: {} settling frames of {} leave none to measure", settle_frames, frames);
  const config::Scenario& scenario = env.scenario();
  const auto every = static_cast<std::size_t>(scenario.science->every_frames);
  HighOrderRun run;
  run.rate_hz = env.rate_hz();
  run.science_wavelength_m = scenario.science->camera.wavelength_m;
  run.frames = frames;
  run.settle_frames = settle_frames;
  run.modal_residual_um.resize(static_cast<Eigen::Index>(frames - settle_frames), basis.modes());
  run.singular_values = basis.singular_values();

  // closed loop: the frame timing of control::run_closed_loop (a_t from o_t and a_{t-1}).
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(env.action_size()));
  Eigen::VectorXd action(previous.size()), modes(basis.modes());
  double sum2 = 0.0, strehl = 0.0, marechal = 0.0;
  const double nm_to_rad = 2.0 * std::numbers::pi * 1e-9 / run.science_wavelength_m;
  env.reset(seed);
  controller.reset();
  for (std::size_t k = 0; k < frames; ++k) {
    if (k == settle_frames) env.clear_long_exposure();
    controller.act(env.current().observation, previous, action);
    const loop::Step& step = env.step(action);
    previous = step.applied;
    if (progress && (k + 1) % 1000 == 0) progress(k + 1);
    if (k < settle_frames) continue;
    // measure: the pupil residual every frame, the Strehl ratio on the science frames, the modes' residual.
    const double rms = env.residual_rms_nm();
    sum2 += rms * rms;
    if (env.frame() % every == 0) {
      strehl += env.strehl();
      marechal += std::exp(-std::pow(rms * nm_to_rad, 2));
    }
    if (step.runaway) ++run.runaway_frames;
    basis.coefficients(step.residual, modes);
    run.modal_residual_um.row(static_cast<Eigen::Index>(k - settle_frames)) = modes.transpose();
  }
  if (progress) progress(frames);

  // long exposures and the last frame's residual.
  run.science_frames = env.science_frames();
  const auto evaluated = static_cast<double>(frames - settle_frames);
  run.residual_rms_nm = std::sqrt(sum2 / evaluated);
  run.strehl = run.science_frames > 0 ? strehl / static_cast<double>(run.science_frames) : 0.0;
  run.marechal_strehl = run.science_frames > 0 ? marechal / static_cast<double>(run.science_frames) : 0.0;
  run.separation_lambda_d = env.camera().separations_lambda_d();
  run.contrast.resize(run.separation_lambda_d.size());
  env.contrast_curve(run.contrast);
  run.psf = env.long_exposure_psf();
  run.coronagraph = env.long_exposure_coronagraph();
  run.focal_pixel_lambda_d = 1.0 / scenario.science->camera.focal_q;
  const int n = scenario.telescope->pupil_samples;
  run.pupil_pixel_m = scenario.telescope->diameter_m / n;
  const Eigen::VectorXd& opd = env.residual_opd_m();
  const Eigen::VectorXd& aperture = env.aperture();
  const double piston = aperture.dot(opd) / aperture.sum();
  run.residual_phase_nm.resize(n, n);
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix) {
      const Eigen::Index i = static_cast<Eigen::Index>(iy) * n + ix;
      run.residual_phase_nm(iy, ix) =
          aperture[i] > 0.0 ? 1e9 * (opd[i] - piston) : std::numeric_limits<double>::quiet_NaN();
    }
  }
  return run;
}

nlohmann::json contrast_json(const HighOrderRun& run, const std::vector<int>& at) {
  nlohmann::json out = nlohmann::json::object();
  for (int separation : at) {
    // Annulus k is centred on k lambda/D (ScienceCamera::separations_lambda_d).
    const Eigen::Index k = separation - 1;
    if (k < 0 || k >= run.contrast.size()) {
      fail("contrast at {} lambda/D: the curve covers 1 to {} lambda/D (science.focal_num_airy)", separation,
           run.contrast.size());
    }
    out[std::to_string(separation)] = run.contrast[k];
  }
  return out;
}

nlohmann::json highorder_summary(const HighOrderRun& run) {
  return {{"residual_rms_nm", run.residual_rms_nm},
          {"strehl", run.strehl},
          {"marechal_strehl", run.marechal_strehl},
          {"contrast", contrast_json(run)},
          {"frames", run.frames},
          {"settle_frames", run.settle_frames},
          {"science_frames", run.science_frames},
          {"runaway_frames", run.runaway_frames},
          {"modes", run.singular_values.size()},
          {"science_wavelength_m", run.science_wavelength_m},
          {"focal_pixel_lambda_d", run.focal_pixel_lambda_d},
          {"pupil_pixel_m", run.pupil_pixel_m},
          {"units",
           {{"residual_rms_nm", "nm of wavefront (optical path) over the pupil, piston removed"},
            {"strehl", "mean Strehl ratio of the science frames at science_wavelength_m"},
            {"marechal_strehl", "mean exp(-sigma^2), sigma the frame's residual in rad at science_wavelength_m"},
            {"contrast",
             "raw contrast of the coronagraphic long exposure at 2, 3, 5, 8 lambda/D, fraction of the "
             "unaberrated peak (perfect coronagraph)"},
            {"modal", "um of mirror command along each unit-norm mode of the interaction matrix"}}}};
}

void write_highorder_run(const std::filesystem::path& dir, const HighOrderRun& run) {
  Eigen::MatrixXd curve(run.contrast.size(), 2);
  curve << run.separation_lambda_d, run.contrast;
  io::write_csv(dir / "contrast.csv", {"separation_lambda_d", "contrast"}, curve);
  io::write_fits_image(dir / "psf.fits", run.psf, "fraction of the unaberrated peak");
  io::write_fits_image(dir / "coronagraph.fits", run.coronagraph, "fraction of the unaberrated peak");
  io::write_fits_image(dir / "residual_phase.fits", run.residual_phase_nm, "nm");

  // modes: Welch PSDs of 256-frame segments (a shorter run: one segment), and each mode's RMS.
  const auto modes = run.modal_residual_um.cols();
  const int segment = static_cast<int>(std::min<Eigen::Index>(run.modal_residual_um.rows(), 256));
  const stats::Psd psd = stats::welch_psd(run.modal_residual_um, run.rate_hz, segment);
  Eigen::MatrixXd table(psd.frequency_hz.size(), modes + 1);
  table << psd.frequency_hz, psd.power;
  std::vector<std::string> columns{"frequency_hz"};
  for (Eigen::Index m = 0; m < modes; ++m) columns.push_back(fmt::format("mode_{}", m + 1));
  io::write_csv(dir / "modal_psd.csv", columns, table);
  Eigen::MatrixXd rms(modes, 3);
  for (Eigen::Index m = 0; m < modes; ++m) {
    rms(m, 0) = static_cast<double>(m + 1);
    rms(m, 1) = run.singular_values[m];
    rms(m, 2) =
        std::sqrt(run.modal_residual_um.col(m).squaredNorm() / static_cast<double>(run.modal_residual_um.rows()));
  }
  io::write_csv(dir / "modal_rms.csv", {"mode", "singular_value", "rms_um"}, rms);
}

}  // namespace aorl::analysis
