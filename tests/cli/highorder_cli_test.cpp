// `aorl simulate`, `aorl compare` and `aorl report` on the high-order loop (a few hundred frames of the `highorder`
// preset), as a user would type them.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>

#include "../support/command.hpp"
#include "aorl/io/files.hpp"

namespace {

namespace fs = std::filesystem;
using aorl::test_support::CommandResult;
using aorl::test_support::run_aorl;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

fs::path fresh_dir(const std::string& name) {
  const auto dir = fs::temp_directory_path() / ("aorl_cli_highorder_" + name);
  fs::remove_all(dir);
  return dir;
}

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// 0.4 s of the preset with science images every other frame: 40 settling frames, 360 measured.
const std::string kRun = "--scenario highorder --seconds 0.4 --seed 3 --set science.every_frames=2";

TEST(HighOrderCli, SimulateWritesTheRunsFilesAndItsStrehlFollowsItsResidual) {
  const fs::path dir = fresh_dir("simulate");
  const CommandResult r = run_aorl("simulate " + kRun + " --controller integrator --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("nm, Strehl"));
  EXPECT_EQ(read_text(dir / ".aorl-run"), "simulate\n");

  const nlohmann::json s = read_json(dir / "summary.json");
  EXPECT_EQ(s.at("controller"), "integrator");
  EXPECT_EQ(s.at("frames"), 400);
  EXPECT_EQ(s.at("settle_frames"), 40);
  EXPECT_EQ(s.at("science_frames"), 180);
  for (const char* key : {"residual_rms_nm", "strehl", "marechal_strehl", "contrast", "units"}) {
    EXPECT_TRUE(s.contains(key)) << key;
  }
  for (const char* at : {"2", "3", "5", "8"}) EXPECT_GT(s.at("contrast").at(at).get<double>(), 0.0) << at;
  // Closed loop on r0 = 0.15 m: well corrected at 1.6 um, far from the open loop's ~1100 nm.
  const double rms_nm = s.at("residual_rms_nm").get<double>();
  const double strehl = s.at("strehl").get<double>();
  EXPECT_GT(rms_nm, 50.0);
  EXPECT_LT(rms_nm, 300.0);
  // Marechal: S ~ exp(-sigma^2), sigma the residual in rad at 1.6 um (0.55 rad here; the next terms of the expansion
  // are of order sigma^4 / 2 ~ 0.05, and they partly cancel for a near-Gaussian phase). The per-frame mean is a
  // little above exp(-<sigma^2>) (Jensen), by the frames' spread.
  const double sigma = 2.0 * std::numbers::pi * rms_nm * 1e-9 / 1.6e-6;
  EXPECT_NEAR(strehl, std::exp(-sigma * sigma), 0.03);
  EXPECT_NEAR(strehl, s.at("marechal_strehl").get<double>(), 0.03);
  EXPECT_GE(s.at("marechal_strehl").get<double>(), std::exp(-sigma * sigma) - 1e-12);

  // The contrast curve: separations 1 .. 9 lambda/D (the field's half-width is 10 lambda/D).
  const auto curve = aorl::io::read_csv(dir / "contrast.csv");
  EXPECT_THAT(curve.columns, ElementsAre("separation_lambda_d", "contrast"));
  ASSERT_EQ(curve.data.rows(), 9);
  EXPECT_DOUBLE_EQ(curve.data(2, 0), 3.0);
  EXPECT_DOUBLE_EQ(curve.data(2, 1), s.at("contrast").at("3").get<double>());

  // The long exposure: 40 x 40 focal pixels, its centre the mean Strehl ratio (normalised to the unaberrated peak).
  const auto psf = aorl::io::read_fits(dir / "psf.fits");
  ASSERT_TRUE(psf.image);
  ASSERT_EQ(psf.data.rows(), 40);
  ASSERT_EQ(psf.data.cols(), 40);
  EXPECT_LE(psf.data.maxCoeff(), 1.0);
  EXPECT_GT(psf.data.maxCoeff(), 0.5 * strehl);
  const auto coronagraph = aorl::io::read_fits(dir / "coronagraph.fits");
  EXPECT_LT(coronagraph.data.maxCoeff(), psf.data.maxCoeff());

  // The residual phase: 64 x 64 pupil pixels in nm, NaN off the pupil, piston-free on it.
  const auto phase = aorl::io::read_fits(dir / "residual_phase.fits");
  ASSERT_EQ(phase.data.rows(), 64);
  EXPECT_TRUE(std::isnan(phase.data(0, 0)));
  EXPECT_TRUE(std::isfinite(phase.data(32, 32)));
  double sum = 0.0, sum2 = 0.0;
  int pixels = 0;
  for (Eigen::Index i = 0; i < phase.data.size(); ++i) {
    const double v = phase.data.data()[i];
    if (!std::isfinite(v)) continue;
    sum += v;
    sum2 += v * v;
    ++pixels;
  }
  EXPECT_GT(pixels, 2800);  // pi 32^2 = 3217 pixels in the disk
  EXPECT_LT(std::abs(sum / pixels), 0.2 * std::sqrt(sum2 / pixels));

  // One PSD column per mode of the basis, and each mode's RMS.
  const int modes = s.at("modes").get<int>();
  const auto psd = aorl::io::read_csv(dir / "modal_psd.csv");
  ASSERT_EQ(static_cast<int>(psd.columns.size()), modes + 1);
  EXPECT_EQ(psd.columns.front(), "frequency_hz");
  EXPECT_EQ(psd.columns.back(), "mode_" + std::to_string(modes));
  EXPECT_DOUBLE_EQ(psd.data(psd.data.rows() - 1, 0), 500.0);  // up to Nyquist
  const auto rms = aorl::io::read_csv(dir / "modal_rms.csv");
  EXPECT_THAT(rms.columns, ElementsAre("mode", "singular_value", "rms_um"));
  EXPECT_EQ(rms.data.rows(), modes);
  EXPECT_GE(rms.data(0, 1), rms.data(modes - 1, 1));  // strongest first
}

TEST(HighOrderCli, CompareRunsEveryBaselineOnOneRealizationAndReportsIt) {
  const fs::path dir = fresh_dir("compare");
  const CommandResult r = run_aorl("compare " + kRun + " --id-seconds 0.5 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* row : {"open_loop", "integrator", "modal_gains", "predictive"}) {
    EXPECT_THAT(r.output, HasSubstr(row));
    EXPECT_TRUE(fs::exists(dir / row / "contrast.csv")) << row;
    EXPECT_TRUE(fs::exists(dir / row / "psf.fits")) << row;
  }
  const nlohmann::json s = read_json(dir / "summary.json");
  EXPECT_EQ(s.at("seed"), 3);
  EXPECT_EQ(s.at("fit").at("seed"), 1003);
  EXPECT_EQ(s.at("fit").at("frames"), 500);
  // A worse controller leaves more light at every separation: the open loop against the integrator.
  const auto& open = s.at("open_loop");
  const auto& integrator = s.at("integrator");
  EXPECT_GT(open.at("residual_rms_nm").get<double>(), 3.0 * integrator.at("residual_rms_nm").get<double>());
  EXPECT_LT(open.at("strehl").get<double>(), 0.5 * integrator.at("strehl").get<double>());
  for (const char* at : {"2", "3", "5", "8"}) {
    EXPECT_GT(open.at("contrast").at(at).get<double>(), 1.5 * integrator.at("contrast").at(at).get<double>()) << at;
  }
  const auto curves = aorl::io::read_csv(dir / "contrast.csv");
  EXPECT_THAT(curves.columns,
              ElementsAre("separation_lambda_d", "open_loop", "integrator", "modal_gains", "predictive"));
  EXPECT_THAT(read_text(dir / "table.md"), HasSubstr("| integrator |"));

  // The figures of `aorl report` (compare renders them itself): the contrast curves, and per controller its PSF,
  // residual phase map and modal PSDs.
  EXPECT_TRUE(fs::exists(dir / "figures" / "contrast.png"));
  for (const char* png : {"contrast.png", "psf.png", "residual_phase.png", "modal_psd.png"}) {
    EXPECT_TRUE(fs::exists(dir / "integrator" / "figures" / png)) << png;
  }
  EXPECT_THAT(read_text(dir / "index.html"), HasSubstr("integrator/figures/psf.png"));
}

TEST(HighOrderCli, BadInputIsAClearError) {
  const fs::path dir = fresh_dir("bad");
  CommandResult r = run_aorl("simulate " + kRun + " --controller lqg --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--controller lqg does not run on the high-order scenario 'highorder'"));
  EXPECT_THAT(r.output, HasSubstr("modal-gains"));
  r = run_aorl("simulate " + kRun + " --controller pid --out " + dir.string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("pid"));
  r = run_aorl("simulate " + kRun + " --startup --controller predictive --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--startup does not apply to the high-order loop"));
  r = run_aorl("simulate --scenario vibrations --seconds 0.1 --controller modal-gains --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("modal-gains runs on a high-order scenario only"));
  r = run_aorl("compare " + kRun + " --id-seed 3 --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--id-seed must differ from --seed"));
  EXPECT_FALSE(fs::exists(dir / "summary.json"));
}

}  // namespace
