// One measured run of the high-order loop: the same seed gives the same numbers, the statistics leave out the settling
// frames, and a worse controller leaves more residual in the pupil, in the modes and in the coronagraphic image.

#include "aorl/analysis/highorder_run.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "aorl/config/scenario.hpp"
#include "aorl/control/modal_baselines.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace {

using aorl::analysis::HighOrderRun;
using aorl::analysis::run_highorder;

TEST(HighOrderRun, SettlingFramesAreLeftOutAndRerunsAreIdentical) {
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder", {"science.every_frames=3"}));
  aorl::control::ModalBaselines baselines(env, {});
  auto integrator = baselines.make("integrator");
  const HighOrderRun a = run_highorder(env, *integrator, baselines.basis(), 5, 150, 30);
  const HighOrderRun b = run_highorder(env, *integrator, baselines.basis(), 5, 150, 30);
  EXPECT_EQ(a.residual_rms_nm, b.residual_rms_nm);
  EXPECT_EQ(a.contrast, b.contrast);
  EXPECT_EQ(a.modal_residual_um.rows(), 120);
  EXPECT_EQ(a.modal_residual_um.cols(), baselines.basis().modes());
  EXPECT_EQ(a.science_frames, 40u);  // frames 33, 36, ..., 150
  EXPECT_EQ(aorl::analysis::highorder_settle_frames(150, 1000.0), 15u);
  EXPECT_EQ(aorl::analysis::highorder_settle_frames(5000, 1000.0), 200u);
  EXPECT_THROW(run_highorder(env, *integrator, baselines.basis(), 5, 30, 30), aorl::Error);
  EXPECT_THROW(aorl::analysis::contrast_json(a, {12}), aorl::Error);  // the field reaches 9 lambda/D
}

TEST(HighOrderRun, TheOpenLoopLeavesMoreInThePupilTheModesAndTheCoronagraph) {
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder", {"science.every_frames=3"}));
  aorl::control::ModalBaselines baselines(env, {});
  auto open = baselines.make("none"), integrator = baselines.make("integrator");
  const HighOrderRun o = run_highorder(env, *open, baselines.basis(), 5, 200, 50);
  const HighOrderRun i = run_highorder(env, *integrator, baselines.basis(), 5, 200, 50);
  EXPECT_GT(o.residual_rms_nm, 3.0 * i.residual_rms_nm);
  EXPECT_LT(o.strehl, i.strehl);
  // The low-order modes carry most of the turbulence: the integrator removes most of mode 1.
  const auto rms = [](const HighOrderRun& r, int m) { return std::sqrt(r.modal_residual_um.col(m).squaredNorm()); };
  EXPECT_GT(rms(o, 0), 3.0 * rms(i, 0));
  for (int k : {2, 3, 5}) EXPECT_GT(o.contrast[k - 1], i.contrast[k - 1]) << k << " lambda/D";
  // The residual map: NaN off the pupil, no piston on it.
  EXPECT_TRUE(std::isnan(i.residual_phase_nm(0, 0)));
  double sum = 0.0;
  int pixels = 0;
  for (Eigen::Index k = 0; k < i.residual_phase_nm.size(); ++k) {
    if (std::isfinite(i.residual_phase_nm.data()[k])) {
      sum += i.residual_phase_nm.data()[k];
      ++pixels;
    }
  }
  EXPECT_GT(pixels, 2800);
  EXPECT_LT(std::abs(sum / pixels), 10.0);  // nm, against a residual of ~150 nm
}

}  // namespace
