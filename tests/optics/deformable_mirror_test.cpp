// Gaussian deformable mirror against hcipy v0.7.0 (tests/data/hcipy-highorder, section 2): influence functions,
// surfaces of a poke, a waffle and a random pattern, and the fast separable surface against the exact one.

#include <gtest/gtest.h>

#include <cmath>

#include "aorl/core/error.hpp"
#include "aorl/optics/deformable_mirror.hpp"
#include "../support/csv.hpp"

namespace {

using aorl::optics::DeformableMirror;
using aorl::optics::DeformableMirrorParams;
using aorl::test::highorder_reference;

DeformableMirror hcipy_mirror() {
  DeformableMirrorParams p;
  p.actuators_across = 12;
  p.pitch_m = 8.0 / 12.0;
  return DeformableMirror(p, 64, 8.0);
}

TEST(DeformableMirror, InfluenceFunctionsMatchHcipy) {
  const DeformableMirror dm = hcipy_mirror();
  EXPECT_NEAR(dm.sigma_m(), 0.3422523, 1e-7);
  const auto table = aorl::test::read_table(highorder_reference("dm_actuators.csv"));
  ASSERT_EQ(table.rows(), 144u);
  const Eigen::VectorXd x = table.column("x_m"), y = table.column("y_m");
  const Eigen::VectorXd peak = table.column("if_peak_on_grid"), sum = table.column("if_sum_all_pixels");
  const Eigen::VectorXd count = table.column("if_num_nonzero");
  const Eigen::SparseMatrix<double>& f = dm.influence_functions();
  for (int k = 0; k < 144; ++k) {
    EXPECT_NEAR(dm.actuator_axis_m()[k % 12], x[k], 1e-12);
    EXPECT_NEAR(dm.actuator_axis_m()[k / 12], y[k], 1e-12);
    const Eigen::VectorXd column = f.col(k);
    EXPECT_NEAR(column.maxCoeff(), peak[k], 1e-12) << k;
    EXPECT_NEAR(column.sum(), sum[k], 1e-10) << k;
    EXPECT_EQ(f.col(k).nonZeros(), static_cast<Eigen::Index>(count[k])) << k;
  }
}

TEST(DeformableMirror, SurfacesMatchHcipy) {
  DeformableMirror dm = hcipy_mirror();
  const auto table = aorl::test::read_table(highorder_reference("dm_actuators.csv"));
  for (const char* pattern : {"poke", "waffle", "random"}) {
    const Eigen::VectorXd commands = table.column(std::string(pattern) + "_m");
    const Eigen::VectorXd ref =
        aorl::test::read_map(highorder_reference(std::string("dm_surface_") + pattern + "_64.csv"));
    Eigen::VectorXd exact(64 * 64), fast(64 * 64);
    dm.surface_exact(commands, exact);
    dm.surface(commands, fast);
    const double scale = ref.cwiseAbs().maxCoeff();
    EXPECT_LT((exact - ref).cwiseAbs().maxCoeff(), 1e-12 * scale) << pattern;
    // The separable surface leaves out the 3.8e-8 offset and the cut-off.
    EXPECT_LT((fast - ref).cwiseAbs().maxCoeff(), 1e-7 * commands.cwiseAbs().sum()) << pattern;
    EXPECT_LT((fast - ref).cwiseAbs().maxCoeff(), 1e-6 * scale) << pattern;
  }
}

TEST(DeformableMirror, BadInputIsAnError) {
  DeformableMirrorParams p;
  p.crosstalk = 1.0;
  EXPECT_THROW(DeformableMirror(p, 64, 8.0), aorl::Error);
  p.crosstalk = 0.15;
  p.actuators_across = 0;
  EXPECT_THROW(DeformableMirror(p, 64, 8.0), aorl::Error);
}

}  // namespace
