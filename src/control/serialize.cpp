#include "aorl/control/serialize.hpp"

#include "aorl/control/integrator.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/core/error.hpp"

namespace aorl::control {

namespace {

nlohmann::json predictor_to_json(const LinearPredictor& p) {
  nlohmann::json startup = nlohmann::json::array();
  for (const LinearPredictor& s : p.startup) startup.push_back(predictor_to_json(s));
  nlohmann::json settling = nlohmann::json::array();
  for (const LinearPredictor& s : p.settling) settling.push_back(predictor_to_json(s));
  return {{"coefficients", std::vector<double>(p.coefficients.data(), p.coefficients.data() + p.coefficients.size())},
          {"average_frames", p.average_frames},
          {"horizon_frames", p.horizon_frames},
          {"mean", p.mean},
          {"fit_error_variance", p.fit_error_variance},
          {"startup", startup},
          {"settling", settling}};
}

LinearPredictor predictor_from_json(const nlohmann::json& j) {
  LinearPredictor p;
  const auto w = j.at("coefficients").get<std::vector<double>>();
  p.coefficients = Eigen::Map<const Eigen::VectorXd>(w.data(), static_cast<Eigen::Index>(w.size()));
  p.average_frames = j.value("average_frames", std::vector<double>{});
  if (static_cast<Eigen::Index>(p.average_frames.size()) >= p.coefficients.size()) {
    fail("a predictor with {} averages has {} coefficients: none for its past values", p.average_frames.size(),
         p.coefficients.size());
  }
  p.horizon_frames = j.at("horizon_frames").get<int>();
  p.mean = j.at("mean").get<double>();
  p.fit_error_variance = j.value("fit_error_variance", 0.0);
  if (j.contains("startup")) {
    for (const auto& s : j.at("startup")) p.startup.push_back(predictor_from_json(s));
  }
  if (j.contains("settling")) {
    for (const auto& s : j.at("settling")) p.settling.push_back(predictor_from_json(s));
  }
  return p;
}

}  // namespace

nlohmann::json controller_to_json(const Controller& controller) {
  if (const auto* integrator = dynamic_cast<const Integrator*>(&controller)) {
    return {{"kind", "integrator"},
            {"gain", integrator->gain()},
            {"leak", integrator->leak()},
            {"action_size", integrator->action_size()}};
  }
  if (const auto* predictive = dynamic_cast<const PredictiveController*>(&controller)) {
    nlohmann::json predictors = nlohmann::json::array();
    for (const LinearPredictor& p : predictive->predictors()) predictors.push_back(predictor_to_json(p));
    return {{"kind", "predictive"}, {"lag_frames", predictive->lag_frames()}, {"predictors", predictors}};
  }
  fail("the {} controller cannot be written to a file (only the integrator and the predictive controller)",
       controller.name());
}

std::unique_ptr<Controller> controller_from_json(const nlohmann::json& json, const std::string& source) {
  std::string kind;
  try {
    kind = json.at("kind").get<std::string>();
    if (kind == "integrator") {
      return std::make_unique<Integrator>(json.at("gain").get<double>(), json.value("leak", 0.0),
                                          json.value("action_size", std::size_t{2}));
    }
    if (kind == "predictive") {
      std::vector<LinearPredictor> predictors;
      for (const auto& p : json.at("predictors")) predictors.push_back(predictor_from_json(p));
      return std::make_unique<PredictiveController>(std::move(predictors), json.at("lag_frames").get<int>());
    }
  } catch (const nlohmann::json::exception& e) {
    fail("{}: the {} controller is unreadable: {}", source, kind.empty() ? "base" : kind, e.what());
  } catch (const Error& e) {
    fail("{}: {}", source, e.what());
  }
  fail("{}: unknown controller kind '{}' (expected integrator or predictive)", source, kind);
}

}  // namespace aorl::control
