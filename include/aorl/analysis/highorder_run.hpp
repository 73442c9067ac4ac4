#pragma once
// One evaluation run of a controller on the high-order loop and its run folder's files: the residual wavefront RMS,
// the Strehl ratio and the raw contrast curve of the long exposures, the long-exposure images, the last frame's
// residual phase map and the per-mode residual PSDs (docs/highorder.md, "Runs").

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>

#include "aorl/control/controller.hpp"
#include "aorl/control/modal.hpp"

namespace aorl::loop {
class HighOrderEnvironment;
}

namespace aorl::analysis {

/// What a run of run_highorder() measured over its frames after the settling ones.
struct HighOrderRun {
  double rate_hz = 0.0;
  double science_wavelength_m = 0.0;
  std::size_t frames = 0;          ///< All frames run, settling included.
  std::size_t settle_frames = 0;   ///< Frames left out of every statistic (the loop's convergence).
  std::size_t science_frames = 0;  ///< Science frames in the long exposures.
  std::size_t runaway_frames = 0;  ///< Evaluated frames flagged as runaway (Step::runaway).
  double residual_rms_nm = 0.0;    ///< sqrt of the mean square of the per-frame pupil residual RMS, nm.
  double strehl = 0.0;             ///< Mean Strehl ratio of the science frames.
  /// Mean of exp(-sigma_t^2) over the science frames, sigma_t the frame's residual RMS in rad at the science
  /// wavelength (the Marechal approximation of `strehl`).
  double marechal_strehl = 0.0;
  Eigen::VectorXd separation_lambda_d;  ///< Annulus centres of the contrast curve, lambda/D.
  Eigen::VectorXd contrast;             ///< Raw contrast of the coronagraphic long exposure at those separations.
  Eigen::MatrixXd psf;                  ///< Long-exposure image, normalised to the unaberrated peak (rows = y).
  Eigen::MatrixXd coronagraph;          ///< Long-exposure coronagraphic image, same normalisation.
  double focal_pixel_lambda_d = 0.0;    ///< Focal pixel size of the images, lambda/D.
  Eigen::MatrixXd residual_phase_nm;    ///< The last frame's residual OPD (piston removed), nm; NaN off the pupil.
  double pupil_pixel_m = 0.0;           ///< Pupil pixel size of that map, m.
  /// Modal coefficients of the noise-free residual slopes per evaluated frame (rows = frames, columns = the modes of
  /// the basis, strongest first), um of mirror command along each unit-norm mode.
  Eigen::MatrixXd modal_residual_um;
  Eigen::VectorXd singular_values;  ///< The basis's singular values, lambda/d of slope per um.
};

/// The settling frames of a run of `frames` frames: 0.2 s at `rate_hz`, or a tenth of a shorter run.
std::size_t highorder_settle_frames(std::size_t frames, double rate_hz);

/// Resets `env` with `seed` and `controller`, runs `frames` frames and measures every frame after `settle_frames`
/// (the long exposures are cleared there). `basis` gives the modes of the modal residual. `progress`, if given, is
/// called every 1000 frames with the number done. Throws aorl::Error if settle_frames >= frames.
HighOrderRun run_highorder(loop::HighOrderEnvironment& env, control::Controller& controller,
                           const control::ModalBasis& basis, std::uint64_t seed, std::size_t frames,
                           std::size_t settle_frames, const std::function<void(std::size_t)>& progress = {});

/// The contrast at whole separations `at` (lambda/D, annulus centres), as {"2": c, ...}; throws for a separation
/// outside the curve.
nlohmann::json contrast_json(const HighOrderRun& run, const std::vector<int>& at = {2, 3, 5, 8});

/// summary.json's measured fields of a run: residual_rms_nm, strehl, marechal_strehl, contrast (at 2, 3, 5, 8
/// lambda/D), frames, settle_frames, science_frames, runaway_frames, modes, and their units.
nlohmann::json highorder_summary(const HighOrderRun& run);

/// Writes a run's files into `dir` (docs/highorder.md, "Runs"):
///   contrast.csv        separation_lambda_d, contrast
///   psf.fits            long-exposure PSF (BUNIT: fraction of the unaberrated peak)
///   coronagraph.fits    long-exposure coronagraphic image (same unit)
///   residual_phase.fits the last frame's residual OPD, nm (NaN off the pupil)
///   modal_psd.csv       frequency_hz, mode_1 .. mode_M (Welch, um^2/Hz)
///   modal_rms.csv       mode, singular_value, rms_um
void write_highorder_run(const std::filesystem::path& dir, const HighOrderRun& run);

}  // namespace aorl::analysis
