// The high-order loop behind the Environment contract: sizes from the scenario, the servo lag, the mirror's
// response as the interaction matrix predicts, seeds, stroke limits, the long exposures, and no allocation per step.

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>

#include "aorl/config/scenario.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/highorder_env.hpp"
#include "aorl/loop/tiptilt_env.hpp"

// Counts heap allocations to check that step() never allocates.
// (Not under AddressSanitizer, which owns malloc: the normal build checks it.)
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
extern "C" void* __libc_malloc(std::size_t size);
namespace {
std::atomic<bool> g_count{false};
std::atomic<long> g_mallocs{0};
}  // namespace
extern "C" void* malloc(std::size_t size) {
  if (g_count.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
#define AORL_COUNT_MALLOCS 1
#endif

namespace {

using aorl::loop::HighOrderEnvironment;

// The preset with a smaller sensor and mirror, so that tests build quickly: 8 x 8 lenslets, 9 x 9 actuators.
aorl::config::Scenario small(std::vector<std::string> overrides = {}) {
  overrides.insert(overrides.begin(), {"telescope.pupil_samples=32", "wfs.lenslets=8", "dm.actuators_across=9",
                                       "science.focal_num_airy=6.0"});
  return aorl::config::load_scenario("highorder", overrides);
}

TEST(HighOrderEnvironment, SizesComeFromTheScenario) {
  HighOrderEnvironment env(aorl::config::load_scenario("highorder"));
  EXPECT_EQ(env.action_size(), 17u * 17u);
  EXPECT_EQ(env.observation_size() % 2, 0u);
  EXPECT_GT(env.observation_size(), 2u * 150u);  // about pi/4 of the 256 lenslets are lit
  EXPECT_LT(env.observation_size(), 2u * 256u);
  const Eigen::VectorXd& o = env.reset(1);
  EXPECT_EQ(static_cast<std::size_t>(o.size()), env.observation_size());
  EXPECT_EQ(env.interaction_matrix().rows(), static_cast<Eigen::Index>(env.observation_size()));
  EXPECT_EQ(env.interaction_matrix().cols(), static_cast<Eigen::Index>(env.action_size()));
  // Open loop: a few hundred nm of residual at r0 = 0.15 m over 8 m, and the spots move.
  EXPECT_GT(env.residual_rms_nm(), 300.0);
  EXPECT_LT(env.residual_rms_nm(), 3000.0);
  EXPECT_GT(o.norm(), 0.0);
}

TEST(HighOrderEnvironment, ACommandReachesTheMirrorAfterTheLagAsTheInteractionMatrixPredicts) {
  // Almost no turbulence (r0 = 100 m), so the slopes are the mirror's.
  HighOrderEnvironment env(small({"atmosphere.r0_m=100.0"}));
  env.reset(3);
  const Eigen::VectorXd before = env.current().observation;
  Eigen::VectorXd action = Eigen::VectorXd::Zero(env.action_size());
  action[40] = 0.01;  // 10 nm on the central actuator
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(env.action_size());
  env.step(action);   // frame 1: not yet (lag 2)
  EXPECT_EQ(env.current().correction.norm(), 0.0);
  env.step(zero);     // frame 2: on the mirror
  EXPECT_DOUBLE_EQ(env.current().correction[40], 0.01);
  // The residual is turbulence minus mirror: o = D (x - DM), so the poke moves the slopes by -D a.
  const Eigen::VectorXd change = env.current().observation - before;
  const Eigen::VectorXd predicted = -env.interaction_matrix().col(40) * 0.01;
  // The atmosphere moved 2 cm meanwhile; at r0 = 100 m that is negligible against the poke.
  EXPECT_LT((change - predicted).norm(), 0.05 * predicted.norm());
  EXPECT_GT(predicted.norm(), 1e-3);
}

TEST(HighOrderEnvironment, SameSeedSameFramesAndStrokeLimitIsFlagged) {
  HighOrderEnvironment a(small()), b(small());
  a.reset(9);
  b.reset(9);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(a.action_size());
  for (int k = 0; k < 20; ++k) {
    a.step(zero);
    b.step(zero);
  }
  EXPECT_EQ((a.current().observation - b.current().observation).norm(), 0.0);
  b.reset(10);
  EXPECT_GT((a.reset(9) - b.current().observation).norm(), 0.0);

  HighOrderEnvironment limited(small({"dm.stroke_limit_um=0.05", "dm.action_limit_um=0.2"}));
  limited.reset(1);
  Eigen::VectorXd push = Eigen::VectorXd::Constant(limited.action_size(), 1.0);  // clipped to 0.2 per frame
  limited.step(push);
  EXPECT_DOUBLE_EQ(limited.current().applied[0], 0.2);
  limited.step(push);
  EXPECT_TRUE(limited.current().runaway);
  EXPECT_DOUBLE_EQ(limited.current().correction.maxCoeff(), 0.05);
}

TEST(HighOrderEnvironment, LongExposuresAndContrastCurve) {
  HighOrderEnvironment env(small());
  env.reset(2);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(env.action_size());
  for (int k = 0; k < 9; ++k) env.step(zero);
  EXPECT_EQ(env.science_frames(), 10u);
  Eigen::VectorXd curve(env.camera().separations_lambda_d().size());
  env.contrast_curve(curve);
  // Open loop at 1.6 um: a seeing halo well above the coronagraph's zero, below the PSF peak.
  EXPECT_GT(curve.minCoeff(), 1e-5);
  EXPECT_LT(curve.maxCoeff(), 1.0);
  EXPECT_LT(env.strehl(), 0.2);
  EXPECT_NEAR(env.long_exposure_psf().sum() / env.long_exposure_psf().size(), env.long_exposure_psf().mean(), 1e-12);
}

TEST(HighOrderEnvironment, NoTelescopeIsAnError) {
  EXPECT_THROW(HighOrderEnvironment(aorl::config::load_scenario("vibrations")), aorl::Error);
  // And the tip/tilt loop refuses a high-order scenario rather than ignoring its tables.
  EXPECT_THROW(aorl::loop::TipTiltEnvironment(aorl::config::load_scenario("highorder")), aorl::Error);
}

#if defined(AORL_COUNT_MALLOCS)
TEST(HighOrderEnvironment, StepDoesNotAllocate) {
  HighOrderEnvironment env(small({"wfs.photons_per_frame=1e5", "wfs.read_noise_e=1.0"}));
  env.reset(4);
  const Eigen::VectorXd action = Eigen::VectorXd::Constant(env.action_size(), 1e-3);
  env.step(action);
  g_mallocs = 0;
  g_count = true;
  for (int k = 0; k < 50; ++k) env.step(action);
  g_count = false;
  EXPECT_EQ(g_mallocs.load(), 0);
}
#endif

}  // namespace
