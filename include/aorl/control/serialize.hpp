#pragma once
// Controllers as JSON, so that a file can carry one (a residual RL policy carries the base controller it corrects).
//
//   {"kind": "integrator", "gain": g, "leak": l, "action_size": A}
//   {"kind": "predictive", "lag_frames": tau,
//    "predictors": [{"coefficients": [w_0, ...], "horizon_frames": tau, "mean": m, "fit_error_variance": v,
//                    "startup": [{...}, ...]}, ...]}    (one predictor per axis, as LinearPredictor)
// Numbers are written with enough digits to read back the same doubles.

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "aorl/control/controller.hpp"

namespace aorl::control {

/// The JSON of an Integrator or a PredictiveController; throws aorl::Error for another controller.
nlohmann::json controller_to_json(const Controller& controller);

/// The controller a JSON document of controller_to_json() describes; `source` names the document in errors
/// (aorl::Error on an unknown kind, a missing or mistyped key, or values the controller refuses).
std::unique_ptr<Controller> controller_from_json(const nlohmann::json& json, const std::string& source);

}  // namespace aorl::control
