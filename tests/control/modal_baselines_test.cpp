// The high-order baselines: each name builds its controller, a name that is none of them is an error naming them, the
// fits are made on their own seed and are the same whatever was built before.

#include "aorl/control/modal_baselines.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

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

TEST(ModalBaselines, OptionsOutOfTheirDomainAreErrors) {
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder"));
  ModalBaselineOptions options;
  options.gain = 0.0;
  EXPECT_THROW(ModalBaselines(env, options), aorl::Error);
  options = ModalBaselineOptions{};
  options.fit_frames = 5;  // fewer than 4 past values and a lag of 2 frames need
  EXPECT_THROW(ModalBaselines(env, options), aorl::Error);
}

}  // namespace
