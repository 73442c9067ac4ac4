// The step kernel's tanh approximation against std::tanh.

#include "aorl/rt/kernel.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace aorl::rt::detail {
namespace {

TEST(RtKernel, TanhApproximationIsWithinOneMillionth) {
  double worst = 0.0;
  for (int k = -200000; k <= 200000; ++k) {
    const float x = static_cast<float>(k) * 1e-4f;  // -20 .. 20
    const double err = std::abs(double{tanh_approx(x)} - std::tanh(double{x}));
    worst = std::max(worst, err);
    ASSERT_LE(std::abs(tanh_approx(x)), 1.0f) << x;
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_EQ(tanh_approx(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(tanh_approx(1e-5f), 1e-5f);
  EXPECT_FLOAT_EQ(tanh_approx(-1e-20f), -1e-20f);
  EXPECT_EQ(tanh_approx(-3.0f), -tanh_approx(3.0f));
  EXPECT_FLOAT_EQ(tanh_approx(std::numeric_limits<float>::infinity()), 1.0f);
  EXPECT_TRUE(std::isnan(tanh_approx(std::numeric_limits<float>::quiet_NaN())));
  RecordProperty("max_abs_error", std::to_string(worst));
}

}  // namespace
}  // namespace aorl::rt::detail
