// The high-order baselines: each name builds its controller, a name that is none of them is an error naming them, the
// fits are made on their own seed and are the same whatever was built before.

#include "aorl/control/modal_baselines.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "aorl/config/scenario.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace {

using aorl::control::ModalBaselineOptions;
using aorl::control::ModalBaselines;

ModalBaselineOptions short_fit() {
  ModalBaselineOptions options;
  options.fit_frames = 300;
  return options;
}

TEST(ModalBaselines, BuildEachBaselineAndRefuseOtherNames) {
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder"));
  ModalBaselines baselines(env, short_fit());
  EXPECT_EQ(baselines.basis().modes(), 239);  // 289 actuators, those below 5 % of the largest singular value dropped
  EXPECT_EQ(baselines.make("none")->name(), "none");
  EXPECT_EQ(baselines.make("integrator")->name(), "integrator");
  EXPECT_EQ(baselines.make("modal-gains")->name(), "modal-integrator");
  EXPECT_EQ(baselines.make("predictive")->name(), "predictive");
  try {
    baselines.make("lqg");
    FAIL() << "no error";
  } catch (const aorl::Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("'lqg'"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("none, integrator, modal-gains, predictive"));
  }
}

TEST(ModalBaselines, PerModeGainsAreCappedAndDoNotDependOnWhatRanBefore) {
  const auto scenario = aorl::config::load_scenario("highorder");
  aorl::loop::HighOrderEnvironment first_env(scenario), second_env(scenario);
  ModalBaselines first(first_env, short_fit()), second(second_env, short_fit());
  first.make("modal-gains");
  // The second environment runs a realization of its own first: the fit resets to its seed.
  second_env.reset(42);
  for (int k = 0; k < 20; ++k)
    second_env.step(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(second_env.action_size())));
  second.make("predictive");
  second.make("modal-gains");
  ASSERT_EQ(first.modal_gains().size(), first.basis().modes());
  EXPECT_EQ(first.modal_gains(), second.modal_gains());
  EXPECT_GT(first.modal_gains().minCoeff(), 0.0);
  EXPECT_LE(first.modal_gains().maxCoeff(), short_fit().max_modal_gain + 1e-12);
}

// The residual of a run from frame `from` to `to` (exclusive), nm RMS.
double residual_nm(aorl::loop::HighOrderEnvironment& env, aorl::control::Controller& controller, std::uint64_t seed,
                   int from, int to) {
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(env.action_size())),
                  action(previous.size());
  env.reset(seed);
  controller.reset();
  double sum = 0.0;
  for (int k = 0; k < to; ++k) {
    controller.act(env.current().observation, previous, action);
    previous = env.step(action).applied;
    if (k >= from) sum += env.residual_rms_nm() * env.residual_rms_nm();
  }
  return std::sqrt(sum / (to - from));
}

TEST(ModalBaselines, TheIntegratorStaysLockedOverTime) {
  // With every mode at the well-seen modes' leak (0.01) the rim modes drift on seed 1 until the second row of
  // lenslets reads a 4 lambda/d spot shift as zero (its slopes wrap at +-2 lambda/d); from then on (frame ~700) the
  // residual holds at ~550 nm against ~160 nm before.
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder", {"loop.episode_length=3000"}));
  ModalBaselines baselines(env, short_fit());
  const Eigen::VectorXd leaks = baselines.leaks();
  EXPECT_EQ(leaks[0], short_fit().leak);
  EXPECT_EQ(leaks[leaks.size() - 1], short_fit().weak_leak);
  const auto integrator = baselines.make("integrator");
  const double early = residual_nm(env, *integrator, 1, 200, 1000);
  const double late = residual_nm(env, *integrator, 1, 1500, 2500);
  EXPECT_LT(late, 1.3 * early) << "frames 200-1000: " << early << " nm, 1500-2500: " << late << " nm";
  EXPECT_LT(late, 300.0);
}

TEST(ModalBaselines, OptionsOutOfTheirDomainAreErrors) {
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder"));
  ModalBaselineOptions options;
  options.gain = 0.0;
  EXPECT_THROW(ModalBaselines(env, options), aorl::Error);
  options = ModalBaselineOptions{};
  options.fit_frames = 5;  // fewer than 4 past values and a lag of 2 frames need
  EXPECT_THROW(ModalBaselines(env, options), aorl::Error);
  options = ModalBaselineOptions{};
  options.weak_leak = 1.0;
  EXPECT_THROW(ModalBaselines(env, options), aorl::Error);
}

}  // namespace
