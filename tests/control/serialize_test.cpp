#include "aorl/control/serialize.hpp"

#include <gtest/gtest.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

// The commands of `controller` over 300 frames of the power law (seed 5).
Eigen::MatrixXd commands(Controller& controller) {
  config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear"});
  s.loop.episode_length = 300;
  loop::TipTiltEnvironment env(s);
  return control::run_closed_loop(env, controller, 5, 300).command;
}

TEST(ControllerJson, ReadsBackTheSameControllers) {
  config::Scenario s = config::load_scenario("powerlaw", {"sensor.model=linear"});
  PredictiveController predictive =
      fit_predictive(s, 4.0, 2, {.history_frames = 64, .regularization = 1e-6, .startup = true});
  ASSERT_FALSE(predictive.predictors()[0].startup.empty());
  // Through text, as a policy file holds it.
  const auto text = controller_to_json(predictive).dump();
  auto back = controller_from_json(nlohmann::json::parse(text), "test");
  EXPECT_EQ(back->name(), "predictive");
  EXPECT_EQ(commands(*back), commands(predictive));

  // With exponential averages of the past (PredictorOptions::average_frames).
  PredictiveController averaged = fit_predictive(s, 4.0, 2, {8, 1e-6, true, {20.0, 100.0}});
  ASSERT_EQ(averaged.predictors()[0].coefficients.size(), 8 + 2);
  auto averaged_back = controller_from_json(nlohmann::json::parse(controller_to_json(averaged).dump()), "test");
  EXPECT_EQ(commands(*averaged_back), commands(averaged));

  Integrator integrator(0.37, 0.01);
  auto integrator_back = controller_from_json(nlohmann::json::parse(controller_to_json(integrator).dump()), "test");
  EXPECT_EQ(integrator_back->name(), "leaky-integrator");
  EXPECT_EQ(commands(*integrator_back), commands(integrator));
}

TEST(ControllerJson, BadDocumentsAreErrorsNamingTheSource) {
  const auto message = [](const char* text) {
    try {
      controller_from_json(nlohmann::json::parse(text), "policy.pt (aorl.base)");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(read)");
  };
  EXPECT_EQ(message(R"({"kind": "integrator", "gain": 0.3})"), "(read)");
  for (const char* bad : {R"({"kind": "lqg"})", R"({"gain": 0.3})", R"({"kind": "integrator"})",
                          R"({"kind": "predictive", "lag_frames": 3, "predictors": [{"coefficients": "x"}]})",
                          R"({"kind": "predictive", "lag_frames": 0, "predictors": []})",
                          R"({"kind": "predictive", "lag_frames": 3, "predictors": [{"coefficients": [0.5],
                              "average_frames": [10], "horizon_frames": 3, "mean": 0}]})"}) {
    const std::string m = message(bad);
    EXPECT_EQ(m.rfind("policy.pt (aorl.base): ", 0), 0U) << bad << ": " << m;
  }
  OpenLoop open;
  EXPECT_THROW(controller_to_json(open), Error);
}

}  // namespace
}  // namespace aorl::control
