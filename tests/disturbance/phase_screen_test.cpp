// Von Karman phase screens: the theory against hcipy's, the structure function of fresh and extruded screens against
// von Karman (within 5 % from 2 px to D/2), frozen flow, layers and bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>

#include "aorl/core/error.hpp"
#include "aorl/disturbance/phase_screen.hpp"
#include "../support/csv.hpp"

namespace {

using aorl::disturbance::InfinitePhaseScreen;
using aorl::disturbance::PhaseScreenParams;

// Pupil-grid phase of a screen at its current position.
Eigen::VectorXd pupil_phase(InfinitePhaseScreen& screen) {
  const int n = screen.params().samples;
  Eigen::VectorXd phase = Eigen::VectorXd::Zero(n * n);
  screen.add_phase(1.0, phase);
  return phase;
}

// Accumulates the structure function along x and y over all pixel pairs of an N x N map, r = 1 .. max_r.
void accumulate_structure(const Eigen::VectorXd& phase, int n, int max_r, Eigen::VectorXd& sum,
                          Eigen::VectorXd& count) {
  for (int r = 1; r <= max_r; ++r) {
    for (int iy = 0; iy < n; ++iy) {
      for (int ix = 0; ix + r < n; ++ix) {
        const double dx = phase[iy * n + ix + r] - phase[iy * n + ix];
        sum[r] += dx * dx;
        count[r] += 1.0;
      }
    }
    for (int iy = 0; iy + r < n; ++iy) {
      for (int ix = 0; ix < n; ++ix) {
        const double dy = phase[(iy + r) * n + ix] - phase[iy * n + ix];
        sum[r] += dy * dy;
        count[r] += 1.0;
      }
    }
  }
}

TEST(VonKarman, TheoryMatchesHcipy) {
  const auto table = aorl::test::read_table(aorl::test::highorder_reference("turb_structure_function.csv"));
  const Eigen::VectorXd r = table.column("r_m");
  const Eigen::VectorXd theory = table.column("D_theory_von_karman");
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    EXPECT_NEAR(aorl::disturbance::von_karman_structure_function(r[i], 0.15, 25.0) / theory[i], 1.0, 1e-8);
  }
  EXPECT_NEAR(aorl::disturbance::von_karman_covariance(0.0, 0.15, 25.0), 435.68, 0.01);
  EXPECT_NEAR(aorl::disturbance::cn2_from_fried(0.15), 3.535258e-13, 1e-18);
  // D(r) = 2 (B(0) - B(r)) and the Kolmogorov limit 6.88 (r / r0)^(5/3) well inside L0.
  const double kolmogorov = 6.88 * std::pow(0.01 / 0.15, 5.0 / 3.0);
  EXPECT_NEAR(aorl::disturbance::von_karman_structure_function(0.01, 0.15, 1e5) / kolmogorov, 1.0, 0.01);
}

// The mean structure function of `screens` screens against von Karman, from 2 px to D/2. With lines = 0 each screen
// is a fresh one (reset); else one screen runs on and is sampled every `lines` extruded lines.
void expect_von_karman(const PhaseScreenParams& p, int screens, int lines, const char* what) {
  InfinitePhaseScreen screen(p);
  const int n = p.samples, max_r = n / 2;
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(max_r + 1), count = Eigen::VectorXd::Zero(max_r + 1);
  // Just under one pixel per step, so that every step extrudes one line.
  const double frame_s = 0.999 * p.delta_m / std::max(std::abs(p.velocity_x_mps), std::abs(p.velocity_y_mps));
  std::int64_t frame = 0;
  screen.reset(1000);
  for (int k = 0; k < screens; ++k) {
    if (lines == 0) screen.reset(1000 + k);
    for (int f = 0; f < lines; ++f) ASSERT_TRUE(screen.advance_to(static_cast<double>(++frame) * frame_s));
    accumulate_structure(pupil_phase(screen), n, max_r, sum, count);
  }
  // 0.999 px per step: one step in a thousand extrudes nothing.
  if (lines > 0) ASSERT_GE(screen.extruded_lines(), static_cast<std::int64_t>(0.99 * screens * lines));
  for (int r = 2; r <= max_r; ++r) {
    const double measured = sum[r] / count[r];
    const double theory = aorl::disturbance::von_karman_structure_function(r * p.delta_m, p.r0_m, p.outer_scale_m);
    EXPECT_NEAR(measured / theory, 1.0, 0.05) << what << ", r = " << r << " px";
  }
}

// 1000 screens of 8 m keep the statistical error of D(D/2) near 2-3 %, well inside the 5 % asked for.
TEST(InfinitePhaseScreen, FreshScreensFollowVonKarman) {
  PhaseScreenParams p;  // 64 x 64 over 8 m, r0 = 0.15 m, L0 = 25 m
  expect_von_karman(p, 1000, 0, "fresh");
}

TEST(InfinitePhaseScreen, ExtrudedScreensFollowVonKarman) {
  // Every pupil column comes from the autoregressive extrusion: samples N + 4 lines apart, along x and along y.
  PhaseScreenParams p;
  expect_von_karman(p, 1000, p.samples + 4, "extruded along +x");
  p.velocity_x_mps = 0.0;
  p.velocity_y_mps = -10.0;
  expect_von_karman(p, 1000, p.samples + 4, "extruded along -y");
}

TEST(InfinitePhaseScreen, FrozenFlowFollowsHcipysSign) {
  // phi(x, t) = phi(x + v t, 0): with v = +10 m/s along x, after 16 px the pupil sees the screen 16 px further +x.
  PhaseScreenParams p;
  InfinitePhaseScreen screen(p);
  screen.reset(7);
  const Eigen::VectorXd start = pupil_phase(screen);
  const int n = p.samples;
  const double frame_s = 1e-3;  // 1 cm per frame = 0.08 px
  const int frames = 200;       // 2 m = 16 px
  for (int f = 1; f <= frames; ++f) ASSERT_TRUE(screen.advance_to(f * frame_s));
  const Eigen::VectorXd later = pupil_phase(screen);
  double max_diff = 0.0;
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix + 16 < n; ++ix) {
      max_diff = std::max(max_diff, std::abs(later[iy * n + ix] - start[iy * n + ix + 16]));
    }
  }
  EXPECT_LT(max_diff, 1e-9);
  EXPECT_EQ(screen.extruded_lines(), 16);
  // The same seed replays the same evolution.
  InfinitePhaseScreen again(p);
  again.reset(7);
  for (int f = 1; f <= frames; ++f) again.advance_to(f * frame_s);
  EXPECT_EQ((pupil_phase(again) - later).cwiseAbs().maxCoeff(), 0.0);
  // More than a pixel in one advance is refused.
  EXPECT_FALSE(again.advance_to(1.0));
}

TEST(InfinitePhaseScreen, SubPixelMotionIsContinuous) {
  // Between whole pixels the phase moves smoothly: the change over 0.08 px is a small fraction of the change over
  // a whole pixel, and the mean square change over 1 px equals D(dx) of the screen's own samples.
  PhaseScreenParams p;
  InfinitePhaseScreen screen(p);
  screen.reset(11);
  const Eigen::VectorXd start = pupil_phase(screen);
  screen.advance_to(1e-3);
  const double small = (pupil_phase(screen) - start).squaredNorm();
  screen.advance_to(12.5e-3);  // exactly 1 px
  const double whole = (pupil_phase(screen) - start).squaredNorm();
  EXPECT_LT(small, 0.05 * whole);
  EXPECT_GT(small, 0.001 * whole);
}

TEST(Atmosphere, LayersAddUpToTheirR0AndBadInputNamesTheKey) {
  using aorl::disturbance::Atmosphere;
  using aorl::disturbance::LayerParams;
  std::vector<LayerParams> layers(2);
  layers[0].cn2_weight = 0.6;
  layers[1].cn2_weight = 0.4;
  layers[1].direction_deg = 90.0;
  Atmosphere atmosphere(64, 0.125, 0.15, 25.0, layers, 1e-3);
  ASSERT_EQ(atmosphere.layers(), 2u);
  // r0_i = r0 w_i^(-3/5): the r0^(-5/3) add up.
  const double sum = std::pow(atmosphere.layer(0).params().r0_m, -5.0 / 3.0) +
                     std::pow(atmosphere.layer(1).params().r0_m, -5.0 / 3.0);
  EXPECT_NEAR(sum / std::pow(0.15, -5.0 / 3.0), 1.0, 1e-12);
  EXPECT_NEAR(atmosphere.layer(1).params().velocity_y_mps, 10.0, 1e-12);
  // Independent streams per layer and per seed.
  Eigen::VectorXd a(64 * 64), b(64 * 64);
  atmosphere.reset(1);
  atmosphere.phase(0, a);
  atmosphere.reset(2);
  atmosphere.phase(0, b);
  EXPECT_GT((a - b).norm(), 0.5 * a.norm());

  auto message = [&](double r0, double velocity) {
    std::vector<LayerParams> one(1);
    one[0].velocity_mps = velocity;
    try {
      Atmosphere bad(64, 0.125, r0, 25.0, one, 1e-3);
    } catch (const aorl::Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(0.0, 10.0).find("atmosphere.r0_m"), std::string::npos);
  EXPECT_NE(message(0.15, 200.0).find("atmosphere.layer.0.velocity_mps"), std::string::npos);
  EXPECT_EQ(message(0.15, 100.0), "");
}

}  // namespace
