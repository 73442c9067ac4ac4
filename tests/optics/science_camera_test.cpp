// Science camera against hcipy v0.7.0 (tests/data/hcipy-highorder, section 5): Strehl ratios of scaled Kolmogorov
// and DM-fitting-residual screens, exp(-sigma^2) for small sigma, and the perfect coronagraph's contrast curve.

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>

#include "aorl/core/error.hpp"
#include "aorl/optics/aperture.hpp"
#include "aorl/optics/science_camera.hpp"
#include "../support/csv.hpp"

namespace {

using aorl::optics::ScienceCamera;
using aorl::optics::ScienceParams;
using aorl::test::highorder_reference;

// hcipy's set-up: D = 8 m on 128 x 128 with the 4x supersampled disk, 1.6 um, q = 4, 16 lambda/D.
struct Camera {
  Eigen::VectorXd aperture;
  ScienceCamera camera;
};

Camera hcipy_setup() {
  aorl::optics::TelescopeParams t;
  t.pupil_samples = 128;
  const Eigen::VectorXd aperture = aorl::optics::telescope_aperture(t);
  ScienceParams p;
  p.wavelength_m = 1.6e-6;
  p.focal_q = 4;
  p.focal_num_airy = 16.0;
  return {aperture, ScienceCamera(p, aperture, 128, 8.0)};
}

const std::map<std::string, std::string> kScreens{{"kolmogorov", "psf_screen_kolmogorov_128.csv"},
                                                  {"kolmogorov_ttremoved", "psf_screen_kolmogorov_ttremoved_128.csv"},
                                                  {"dm_fit_residual", "psf_screen_dm_fit_residual_128.csv"}};

TEST(ScienceCamera, StrehlMatchesHcipyAndMarechal) {
  Camera s = hcipy_setup();
  const auto table = aorl::test::read_table(highorder_reference("psf_strehl.csv"));
  const Eigen::VectorXd sigma = table.column("sigma_rad"), onaxis = table.column("strehl_focal_onaxis");
  const Eigen::VectorXd peak = table.column("strehl_focal_peak"), marechal = table.column("exp_minus_sigma2");
  Eigen::MatrixXd image;
  const auto& axis = s.camera.focal_axis_lambda_d();
  ASSERT_EQ(axis.size(), 128);
  ASSERT_EQ(axis[64], 0.0);
  for (std::size_t row = 0; row < table.rows(); ++row) {
    const std::string name = table.text(row, "screen");
    const Eigen::VectorXd phase = aorl::test::read_map(highorder_reference(kScreens.at(name))) * sigma[row];
    s.camera.image(phase, false, image);
    EXPECT_NEAR(image(64, 64), onaxis[row], 1e-9) << name << " sigma " << sigma[row];
    EXPECT_NEAR(image.maxCoeff(), peak[row], 1e-9) << name << " sigma " << sigma[row];
    EXPECT_NEAR(s.camera.strehl(phase), onaxis[row], 1e-9) << name << " sigma " << sigma[row];
    // Marechal: exp(-sigma^2) within 0.1 % at 0.1 rad and 1 % at 0.3 rad.
    const double ratio = s.camera.strehl(phase) / marechal[row];
    if (sigma[row] < 0.2) {
      EXPECT_NEAR(ratio, 1.0, 1e-3) << name;
    } else if (sigma[row] < 0.4) {
      EXPECT_NEAR(ratio, 1.0, 1e-2) << name;
    }
    // observe() gives both images and the Strehl in one transform.
    Eigen::MatrixXd psf, coronagraph, direct;
    EXPECT_NEAR(s.camera.observe(phase, psf, &coronagraph), onaxis[row], 1e-9);
    s.camera.image(phase, false, direct);
    EXPECT_LT((psf - direct).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(ScienceCamera, PerfectCoronagraphContrastMatchesHcipy) {
  Camera s = hcipy_setup();
  const auto table = aorl::test::read_table(highorder_reference("psf_contrast_curve.csv"));
  ASSERT_EQ(s.camera.separations_lambda_d().size(), static_cast<Eigen::Index>(table.rows()));
  // hcipy's binned_profile averages over left-closed annuli but counts the last annulus' outer edge too (numpy's
  // histogram): the 4 pixels at exactly 15.5 lambda/D.
  const Eigen::VectorXd counts = table.column("num_pixels");
  const Eigen::Index last = counts.size() - 1;
  EXPECT_EQ((s.camera.annulus_pixels() - counts).head(last).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(counts[last] - s.camera.annulus_pixels()[last], 4.0);
  const Eigen::VectorXd residual = aorl::test::read_map(highorder_reference(kScreens.at("dm_fit_residual")));
  const Eigen::VectorXd kolmo = aorl::test::read_map(highorder_reference(kScreens.at("kolmogorov_ttremoved")));
  Eigen::MatrixXd image;
  Eigen::VectorXd curve(table.rows());
  auto expect_curve = [&](const Eigen::VectorXd& phase, bool coronagraph, const std::string& column) {
    s.camera.image(phase, coronagraph, image);
    s.camera.contrast_curve(image, curve);
    const Eigen::VectorXd ref = table.column(column);
    for (Eigen::Index k = 0; k < curve.size(); ++k) {
      EXPECT_NEAR(curve[k] / ref[k], 1.0, 1e-8) << column << " at " << k + 1 << " lambda/D";
    }
  };
  expect_curve(Eigen::VectorXd::Zero(128 * 128), false, "airy_noncoro_flat");
  expect_curve(0.3 * residual, false, "noncoro_dmres0.3");
  expect_curve(0.3 * residual, true, "coro_dmres0.3");
  expect_curve(0.3 * kolmo, false, "noncoro_kolttrm0.3");
  expect_curve(0.3 * kolmo, true, "coro_kolttrm0.3");
  // A flat wavefront leaves nothing behind the perfect coronagraph.
  s.camera.image(Eigen::VectorXd::Zero(128 * 128), true, image);
  EXPECT_LT(image.maxCoeff(), 1e-25);
}

TEST(ScienceCamera, BadWavelengthNamesTheKey) {
  ScienceParams p;
  p.wavelength_m = 0.0;
  try {
    ScienceCamera camera(p, Eigen::VectorXd::Ones(64 * 64), 64, 8.0);
    FAIL() << "accepted a zero wavelength";
  } catch (const aorl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("science.wavelength_m"), std::string::npos);
  }
}

}  // namespace
