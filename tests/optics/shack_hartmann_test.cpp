// Shack-Hartmann sensor against hcipy v0.7.0 (tests/data/hcipy-highorder, section 3): lenslet geometry and valid
// sub-apertures, slopes of Zernike and Kolmogorov phases for both lenslet layouts, noise, and bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>

#include <Eigen/SVD>

#include "aorl/core/error.hpp"
#include "aorl/optics/aperture.hpp"
#include "aorl/optics/deformable_mirror.hpp"
#include "aorl/optics/shack_hartmann.hpp"
#include "../support/csv.hpp"

namespace {

using aorl::optics::ShackHartmann;
using aorl::optics::ShackHartmannParams;
using aorl::test::highorder_reference;

// hcipy's tutorial sensor: 8 lenslets over 8 m on 64 x 64 pixels, 8 detector pixels per lenslet at lambda/(2d).
ShackHartmannParams hcipy_params(bool on_axis) {
  ShackHartmannParams p;
  p.lenslets = 8;
  p.lenslet_on_axis = on_axis;
  p.detector_pixels = 8;
  p.pixel_scale_lambda_d = 0.5;
  return p;
}

Eigen::VectorXd hcipy_aperture() {
  aorl::optics::TelescopeParams t;
  t.pupil_samples = 64;
  return aorl::optics::telescope_aperture(t);
}

// The weighted RMS sqrt(sum A phi^2 / sum A).
double weighted_rms(const Eigen::VectorXd& phase, const Eigen::VectorXd& a) {
  return std::sqrt(a.dot(phase.cwiseAbs2()) / a.sum());
}

void compare_with_hcipy(const std::string& variant, bool on_axis, int expected_valid) {
  const Eigen::VectorXd aperture = hcipy_aperture();
  ShackHartmann sh(hcipy_params(on_axis), aperture, 64);
  ASSERT_EQ(sh.valid(), expected_valid) << variant;
  const auto table = aorl::test::read_table(highorder_reference("sh_" + variant + "_slopes.csv"));
  ASSERT_EQ(static_cast<int>(table.rows()), sh.valid());
  // The same lenslets in the same order (hcipy's lenslet index runs x fastest, as here).
  const Eigen::VectorXd cx = table.column("x_centre_pupil_m"), cy = table.column("y_centre_pupil_m");
  for (int i = 0; i < sh.valid(); ++i) {
    EXPECT_NEAR(sh.lenslet_centre_px(i).x() * 0.125, cx[i], 1e-9);
    EXPECT_NEAR(sh.lenslet_centre_px(i).y() * 0.125, cy[i], 1e-9);
  }
  const double f_lambda_m = 50 * 0.7e-6;  // hcipy's slopes are metres at the lenslet focal plane
  const Eigen::MatrixXd zernikes = aorl::optics::zernike_basis(7, 2, 8.0, 64);
  const char* names[] = {"tip_Z2", "tilt_Z3", "defocus_Z4", "astig_Z5", "astig_Z6", "coma_Z7", "coma_Z8"};
  Eigen::VectorXd slopes(sh.slopes_size());
  const int nv = sh.valid();
  auto check = [&](const std::string& name, const Eigen::VectorXd& phase, double tolerance) {
    sh.measure(phase, nullptr, slopes);
    const Eigen::VectorXd hx = table.column(name + "_x") / f_lambda_m, hy = table.column(name + "_y") / f_lambda_m;
    Eigen::VectorXd ref(2 * nv);
    ref << hx, hy;
    // Compare the signal (slopes minus the flat reference) relative to its RMS.
    Eigen::VectorXd flat_ref(2 * nv);
    flat_ref << table.column("flat_x") / f_lambda_m, table.column("flat_y") / f_lambda_m;
    const Eigen::VectorXd signal = slopes - sh.reference(), hcipy_signal = ref - flat_ref;
    const double rms = std::sqrt(hcipy_signal.squaredNorm() / (2 * nv));
    const double error = std::sqrt((signal - hcipy_signal).squaredNorm() / (2 * nv));
    // hcipy's gain is 0.91-0.92 of the geometric slope, ours near 1: hcipy lets each spot's wings spread into the
    // neighbouring lenslets' pixels (a full-plane Fresnel propagation), ours keeps each window's own light. After
    // that gain the shapes agree to a few % of the RMS.
    const double gain = signal.dot(hcipy_signal) / hcipy_signal.squaredNorm();
    const double shape = std::sqrt((signal - gain * hcipy_signal).squaredNorm() / (2 * nv));
    EXPECT_GT(gain, 1.05) << variant << " " << name;
    EXPECT_LT(gain, 1.15) << variant << " " << name;
    EXPECT_LT(shape, tolerance * rms) << variant << " " << name << ": error " << error << " of RMS " << rms;
  };
  // The flat reference of the partly lit edge lenslets: hcipy's (up to 0.057 / 0.137 lambda/d) comes from the
  // neighbours' light; here it is the window's own asymmetric pupil only.
  Eigen::VectorXd flat_ref(2 * nv);
  flat_ref << table.column("flat_x") / f_lambda_m, table.column("flat_y") / f_lambda_m;
  EXPECT_LT((sh.reference() - flat_ref).cwiseAbs().maxCoeff(), 0.15) << variant;
  for (int j = 0; j < 7; ++j) check(names[j], 0.5 * zernikes.col(j), 0.08);
  const Eigen::VectorXd kolmo = aorl::test::read_map(highorder_reference("sh_kolmogorov_phase_64.csv"));
  check("kolmo_0.5rad", kolmo * (0.5 / weighted_rms(kolmo, aperture)), 0.08);
}

TEST(ShackHartmann, SquareLayoutMatchesHcipy) { compare_with_hcipy("square", true, 45); }
TEST(ShackHartmann, AlignedLayoutMatchesHcipy) { compare_with_hcipy("aligned", false, 52); }

TEST(ShackHartmann, InteractionMatrixSingularValuesFollowHcipy) {
  // The DM of section 2 (12 x 12, pitch 8/12 m) poked by +-7 nm of surface at 0.7 um. hcipy's matrix is in metres of
  // spot motion (F lambda = 35 um per lambda/d) per metre of surface.
  const Eigen::VectorXd aperture = hcipy_aperture();
  aorl::optics::DeformableMirrorParams dp;
  dp.actuators_across = 12;
  dp.pitch_m = 8.0 / 12.0;
  aorl::optics::DeformableMirror dm(dp, 64, 8.0);
  for (const auto& [variant, on_axis] : {std::pair{"square", true}, std::pair{"aligned", false}}) {
    ShackHartmann sh(hcipy_params(on_axis), aperture, 64);
    const Eigen::MatrixXd m = aorl::optics::interaction_matrix(dm, sh, 0.7e-6, 7e-9) * (50 * 0.7e-6);
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(m).singularValues();
    const std::string file = std::string("sh_") + variant + "_interaction_singular_values.csv";
    const Eigen::VectorXd ref = aorl::test::read_table(highorder_reference(file)).column("singular_value");
    ASSERT_EQ(sv.size(), ref.size()) << variant;  // full row rank: 90 and 104
    // The spectrum has hcipy's shape; its scale carries the same ~10 % gain difference as the slopes.
    const double gain = sv.dot(ref) / ref.squaredNorm();
    EXPECT_GT(gain, 1.0) << variant;
    EXPECT_LT(gain, 1.15) << variant;
    for (Eigen::Index i = 0; i < sv.size() * 9 / 10; ++i) {
      EXPECT_NEAR(sv[i] / (gain * ref[i]), 1.0, 0.1) << variant << " singular value " << i;
    }
    EXPECT_GT(sv[sv.size() - 1] / sv[0], 1e-4) << variant;
  }
}

TEST(ShackHartmann, TiltMovesEverySpotByItsAngle) {
  // A phase ramp of a lambda/D across the pupil moves every spot by a / n lambda/d (n lenslets across).
  const Eigen::VectorXd aperture = hcipy_aperture();
  ShackHartmann sh(hcipy_params(false), aperture, 64);
  const Eigen::MatrixXd tip = aorl::optics::zernike_basis(1, 2, 8.0, 64);  // 2 rho cos(theta) = x / 2 m
  // phase = 2 pi a x / D with a = 2 lambda/D, i.e. 0.25 lambda/d on 8 lenslets.
  const Eigen::VectorXd phase = 2.0 * M_PI * 2.0 * (tip.col(0) * 2.0) / 8.0;
  Eigen::VectorXd slopes(sh.slopes_size());
  sh.measure(phase, nullptr, slopes);
  const Eigen::VectorXd signal = slopes - sh.reference();
  const Eigen::VectorXd x = signal.head(sh.valid());
  // Fully lit lenslets: the COG gain of a +-2 lambda/d window is a little below one (cut Airy wings).
  EXPECT_NEAR(x.mean(), 0.25, 0.03);
  // No y motion, up to the partly lit edge lenslets' asymmetric spots.
  EXPECT_LT(std::sqrt(signal.tail(sh.valid()).squaredNorm() / sh.valid()), 0.01);
}

TEST(ShackHartmann, PhotonNoiseShrinksWithFlux) {
  const Eigen::VectorXd aperture = hcipy_aperture();
  auto spread = [&](double photons) {
    ShackHartmannParams p = hcipy_params(false);
    p.photons_per_frame = photons;
    ShackHartmann sh(p, aperture, 64);
    aorl::Rng rng(5);
    Eigen::VectorXd slopes(sh.slopes_size());
    double sum2 = 0.0;
    for (int k = 0; k < 50; ++k) {
      sh.measure(Eigen::VectorXd::Zero(64 * 64), &rng, slopes);
      sum2 += (slopes - sh.reference()).squaredNorm();
    }
    return std::sqrt(sum2 / (50.0 * sh.slopes_size()));
  };
  const double low = spread(1e4), high = spread(1e6);
  EXPECT_GT(low, 0.0);
  EXPECT_NEAR(low / high, 10.0, 2.0);  // sigma ~ 1 / sqrt(photons)
}

TEST(ShackHartmann, LensletGridThatDoesNotFitIsAnError) {
  ShackHartmannParams p = hcipy_params(false);
  p.lenslets = 7;
  try {
    ShackHartmann sh(p, hcipy_aperture(), 64);
    FAIL() << "accepted 7 lenslets on 64 pixels";
  } catch (const aorl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("wfs.lenslets"), std::string::npos) << e.what();
  }
}

}  // namespace
