#pragma once
// Figures like the paper's from a run folder, rendered with gnuplot (pngcairo), and an HTML index page.
//
// What is drawn depends on the files found in the folder (and in its immediate sub-folders):
//   train_log.csv            -> training_curve.png   episode RMS vs iterations, optimal integrator as a line
//   psd_*.csv, residual_psd.csv -> psd.png          residual temporal PSDs along x (Welch), log-log
//   telemetry_*.csv, telemetry.csv -> timeseries.png residuals along x over the first 500 ms
//   rms_vs_frequency.csv     -> rms_vs_frequency.png RMS vs vibration frequency (varying-vibration experiment)
//   contrast.csv             -> contrast.png        raw contrast vs separation (high-order loop), log y
//   psf.fits                 -> psf.png             long-exposure PSF, log scale (needs summary.json's focal pixel)
//   residual_phase.fits      -> residual_phase.png  residual wavefront of the last frame (needs the pupil pixel)
//   modal_psd.csv            -> modal_psd.png       residual PSDs of modes 1, 10, 50, 100 and the last, log-log
//   summary.json             -> the summary table of index.html

#include <filesystem>
#include <string>
#include <vector>

namespace aorl::report {

/// One rendered figure.
struct Figure {
  std::filesystem::path file;      ///< The PNG written.
  std::string title;               ///< What it shows.
  std::vector<std::string> series; ///< Legend entries.
  std::size_t points = 0;          ///< Data points plotted over all series.
};

/// What render() produced for one folder.
struct Report {
  std::filesystem::path dir;
  std::vector<Figure> figures;
  std::filesystem::path index;     ///< index.html (empty when nothing was found to report).
};

/// Renders every figure the files in `dir` (and its immediate sub-folders) allow into dir/figures/ and writes
/// dir/index.html. Throws aorl::Error if `dir` does not exist or gnuplot fails (naming the script to rerun).
Report render(const std::filesystem::path& dir);

}  // namespace aorl::report
