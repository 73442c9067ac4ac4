// Telescope pupil and Zernike modes against hcipy v0.7.0 (tests/data/hcipy-highorder, section 1) and geometry.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "aorl/core/error.hpp"
#include "aorl/optics/aperture.hpp"
#include "../support/csv.hpp"

namespace {

using aorl::optics::TelescopeParams;
using aorl::test::highorder_reference;

TEST(Aperture, BinaryAndSupersampledDiskMatchHcipy) {
  TelescopeParams p;
  p.diameter_m = 8.0;
  p.pupil_samples = 64;
  p.supersampling = 1;
  const Eigen::VectorXd binary = aorl::optics::telescope_aperture(p);
  const Eigen::VectorXd binary_ref = aorl::test::read_map(highorder_reference("aperture_64_binary.csv"));
  ASSERT_EQ(binary.size(), binary_ref.size());
  EXPECT_EQ((binary - binary_ref).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(binary.sum(), 3228.0);

  p.supersampling = 4;
  const Eigen::VectorXd ss4 = aorl::optics::telescope_aperture(p);
  const Eigen::VectorXd ss4_ref = aorl::test::read_map(highorder_reference("aperture_64_ss4.csv"));
  EXPECT_LT((ss4 - ss4_ref).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(ss4.sum(), 3216.75, 1e-9);

  p.pupil_samples = 128;
  const Eigen::VectorXd ss4_128 = aorl::optics::telescope_aperture(p);
  EXPECT_LT((ss4_128 - aorl::test::read_map(highorder_reference("aperture_128_ss4.csv"))).cwiseAbs().maxCoeff(),
            1e-12);
}

TEST(Aperture, ObstructionAndSpidersRemoveTheirArea) {
  TelescopeParams p;
  p.pupil_samples = 256;
  p.supersampling = 4;
  const double full = aorl::optics::telescope_aperture(p).sum();
  p.obstruction_ratio = 0.3;
  const double obstructed = aorl::optics::telescope_aperture(p).sum();
  // Areas in pixels: the disk is pi (N/2)^2; the obstruction removes 0.3^2 of it.
  const double disk = std::numbers::pi * 128.0 * 128.0;
  EXPECT_NEAR(full / disk, 1.0, 1e-3);
  EXPECT_NEAR((full - obstructed) / disk, 0.09, 1e-3);
  p.spiders = 4;
  p.spider_width_m = 0.125;  // 16 sub-samples across, so the count is exact for arms along the axes
  const double with_spiders = aorl::optics::telescope_aperture(p).sum();
  // Four arms of width 0.125 m from the obstruction's edge (1.2 m) to the rim (4 m); pixel 8/256 m.
  const double arms = 4.0 * 0.125 * (4.0 - 1.2) / std::pow(8.0 / 256.0, 2);
  EXPECT_NEAR((obstructed - with_spiders) / arms, 1.0, 0.01);
  EXPECT_THROW(
      {
        p.obstruction_ratio = 1.0;
        aorl::optics::telescope_aperture(p);
      },
      aorl::Error);
}

TEST(Zernike, NollIndicesFollowHcipy) {
  const std::pair<int, int> expected[] = {{0, 0}, {1, 1}, {1, -1}, {2, 0}, {2, -2}, {2, 2}, {3, -1}, {3, 1},
                                          {3, -3}, {3, 3}, {4, 0}};
  for (int j = 1; j <= 11; ++j) EXPECT_EQ(aorl::optics::noll_to_zernike(j), expected[j - 1]) << "Noll " << j;
}

TEST(Zernike, ModesMatchHcipyAndTheirNorms) {
  const Eigen::MatrixXd basis = aorl::optics::zernike_basis(20, 2, 8.0, 64);
  const auto table = aorl::test::read_table(highorder_reference("zernike_64_noll2-21.csv"));
  ASSERT_EQ(table.rows(), 4096u);
  for (int j = 2; j <= 21; ++j) {
    const Eigen::VectorXd ref = table.column("Z" + std::to_string(j));
    EXPECT_LT((basis.col(j - 2) - ref).cwiseAbs().maxCoeff(), 1e-12) << "Z" << j;
  }
  // The discrete RMS over the binary pupil, as hcipy's norm table.
  const auto norms = aorl::test::read_table(highorder_reference("zernike_64_norm.csv"));
  const Eigen::VectorXd mask = table.column("aperture_binary");
  const Eigen::VectorXd rms_ref = norms.column("rms_binary_pupil");
  for (int j = 0; j < 20; ++j) {
    const double rms = std::sqrt(basis.col(j).cwiseAbs2().cwiseProduct(mask).sum() / mask.sum());
    EXPECT_NEAR(rms, rms_ref[j], 1e-12);
    EXPECT_NEAR(rms, 1.0, 0.013);  // Noll normalisation, up to the pupil's pixelation
  }
}

}  // namespace
