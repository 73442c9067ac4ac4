// Controllers (integrator, LQG, predictive, the learned policies through LibTorch or the runtime) behind one Python
// class, and the closed-loop run of control::run_closed_loop. The defaults of the fits are the CLI's (apps/aorl/common).

#include <memory>

#include <fmt/format.h>
#include <pybind11/stl.h>

#include "aorl/control/closed_loop.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/lqg.hpp"
#include "aorl/control/predictive.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "bindings.hpp"
#include "common.hpp"
#include "rl_controller.hpp"

namespace aorl::python {

namespace {

constexpr Eigen::Index kSize = 2;

template <typename T>
T arg(const py::kwargs& kwargs, const char* key, T fallback) {
  return kwargs.contains(key) && !kwargs[key].is_none() ? kwargs[key].cast<T>() : fallback;
}

const ScenarioHandle& scenario_arg(const py::kwargs& kwargs) {
  if (!kwargs.contains("scenario")) throw py::type_error("missing the scenario");
  return kwargs["scenario"].cast<const ScenarioHandle&>();
}

/// A controller with the memory of its last command, so that act() can run without the previous action.
class Controller {
 public:
  // kind: open_loop | integrator | optimal_integrator | lqg | predictive | runtime | torch; the arguments by name.
  Controller(const std::string& kind, const py::kwargs& kwargs) : kind_(kind) {
    if (kind == "open_loop") {
      controller_ = std::make_unique<control::OpenLoop>();
    } else if (kind == "integrator") {
      controller_ = std::make_unique<control::Integrator>(arg(kwargs, "gain", 0.0), arg(kwargs, "leak", 0.0));
      info_ = {{"gain", arg(kwargs, "gain", 0.0)}, {"leak", arg(kwargs, "leak", 0.0)}};
    } else if (kind == "optimal_integrator") {
      const config::Scenario& scenario = scenario_arg(kwargs).scenario;
      const double seconds = cli::tune_seconds_for(scenario, arg(kwargs, "seconds", 0.0), false);
      const auto seed = arg<std::uint64_t>(kwargs, "seed", 1001);
      control::GainSearch search;
      {
        py::gil_scoped_release release;
        search = control::tune_integrator(scenario, seconds, seed);
      }
      controller_ = std::make_unique<control::Integrator>(search.gain);
      info_ = {{"gain", search.gain}, {"rms", search.rms}, {"gains", search.gains},
               {"rms_values", search.rms_values}, {"seconds_per_gain", seconds}, {"seed", seed}};
    } else if (kind == "lqg") {
      const config::Scenario& scenario = scenario_arg(kwargs).scenario;
      const double seconds = cli::id_seconds_for(scenario, arg(kwargs, "seconds", 0.0), 0);
      const auto seed = arg<std::uint64_t>(kwargs, "seed", 1001);
      control::IdentificationOptions identification;
      identification.turbulence_order = arg(kwargs, "turbulence_order", 2);
      control::LqgOptions options;
      options.command_penalty = arg(kwargs, "command_penalty", options.command_penalty);
      const double gain = arg(kwargs, "gain", 0.0);
      std::unique_ptr<control::Lqg> lqg;
      {
        py::gil_scoped_release release;
        lqg = std::make_unique<control::Lqg>(
            control::fit_lqg(scenario, seconds, seed, gain, identification, options));
      }
      controller_ = std::move(lqg);
      info_ = {{"seconds", seconds}, {"seed", seed}, {"gain", gain},
               {"turbulence_order", identification.turbulence_order}};
    } else if (kind == "predictive") {
      const config::Scenario& scenario = scenario_arg(kwargs).scenario;
      control::PredictorOptions options = cli::predictor_options(
          arg(kwargs, "history", 64), arg(kwargs, "startup", false), arg(kwargs, "averages", std::vector<double>{}));
      if (kwargs.contains("regularization") && !kwargs["regularization"].is_none()) {
        options.regularization = kwargs["regularization"].cast<double>();
      }
      const double seconds = cli::id_seconds_for(scenario, arg(kwargs, "seconds", 0.0), cli::memory_frames(options));
      const auto seed = arg<std::uint64_t>(kwargs, "seed", 1001);
      const double gain = arg(kwargs, "gain", 0.0);
      std::unique_ptr<control::PredictiveController> predictive;
      {
        py::gil_scoped_release release;
        predictive = std::make_unique<control::PredictiveController>(
            control::fit_predictive(scenario, seconds, seed, options, gain));
      }
      controller_ = std::move(predictive);
      info_ = {{"seconds", seconds}, {"seed", seed}, {"gain", gain}, {"history_frames", options.history_frames},
               {"startup", options.startup}, {"average_frames", options.average_frames},
               {"regularization", options.regularization}};
    } else if (kind == "runtime" || kind == "torch") {
      const auto path = arg<std::string>(kwargs, "path", "");
      // Checked against the tip/tilt loop's sizes as the CLI checks them against its environment.
      config::Scenario any = config::load_scenario("vibrations");
      any.sensor.model = "linear";
      const loop::TipTiltEnvironment env(any);
      cli::RlController rl = cli::load_rl_controller(path, kind == "runtime" ? "rt" : "torch", env);
      controller_ = std::move(rl.controller);
      info_ = rl.describe();
    } else {
      throw py::value_error(fmt::format("controller kind \"{}\": expected open_loop, integrator, optimal_integrator, "
                                        "lqg, predictive, runtime or torch", kind));
    }
    previous_ = Eigen::VectorXd::Zero(kSize);
    action_ = Eigen::VectorXd::Zero(kSize);
    observation_ = Eigen::VectorXd::Zero(kSize);
  }

  std::string name() const { return controller_->name(); }
  const std::string& kind() const { return kind_; }
  const nlohmann::json& info() const { return info_; }
  control::Controller& controller() { return *controller_; }

  void reset() {
    controller_->reset();
    previous_.setZero();
  }

  py::array_t<double> act(py::handle observation, py::handle previous) {
    read_vector(observation, kSize, "observation", false, observation_);
    if (!previous.is_none()) read_vector(previous, kSize, "previous_action", false, previous_);
    controller_->act(observation_, previous_, action_);
    previous_ = action_;
    return vector_array(action_);
  }

 private:
  std::string kind_;
  std::unique_ptr<control::Controller> controller_;
  nlohmann::json info_ = nlohmann::json::object();
  Eigen::VectorXd previous_, action_, observation_;
};

// control::run_closed_loop on the scenario with its episode as long as the run (as `aorl simulate` does), without the GIL.
py::dict simulate(const ScenarioHandle& handle, Controller& controller, double seconds, std::uint64_t seed) {
  const std::size_t frames = cli::frames_for(handle.scenario, seconds);
  config::Scenario run = handle.scenario;
  run.loop.episode_length = static_cast<int>(frames);
  control::Telemetry t;
  {
    py::gil_scoped_release release;
    loop::TipTiltEnvironment env(run);
    t = control::run_closed_loop(env, controller.controller(), seed, frames);
  }
  Eigen::VectorXd time(static_cast<Eigen::Index>(frames));
  for (Eigen::Index k = 0; k < time.size(); ++k) time[k] = static_cast<double>(k) / t.rate_hz;
  py::dict out;
  out["rate_hz"] = t.rate_hz;
  out["t_s"] = vector_array(time);
  out["disturbance"] = matrix_array(t.disturbance);
  out["residual"] = matrix_array(t.residual);
  out["observation"] = matrix_array(t.observation);
  out["command"] = matrix_array(t.command);
  out["correction"] = matrix_array(t.correction);
  out["reward"] = vector_array(t.reward);
  out["runaway_frames"] = t.runaway_frames;
  return out;
}

}  // namespace

void bind_controllers(py::module_& m) {
  py::class_<Controller>(m, "Controller",
                         "A controller: reset() at the start of an episode, act(observation, previous_action) -> "
                         "action once per frame.")
      .def(py::init<const std::string&, const py::kwargs&>(), py::arg("kind"))
      .def_property_readonly("name", &Controller::name, "Name for reports, e.g. \"integrator\".")
      .def_property_readonly("kind", &Controller::kind)
      .def_property_readonly(
          "info", [](const Controller& c) { return to_python(c.info()); },
          "What the controller was built from (gain search, identification run, policy file), as a dict.")
      .def("reset", &Controller::reset, "Clears the controller's memory: the start of an episode.")
      .def("act", &Controller::act, py::arg("observation"), py::arg("previous_action") = py::none(),
           "The command a_t (rad RMS, incremental, shape (2,)) for the observation o_t (lambda/D) and the command "
           "applied at the previous frame a_{t-1} (after clipping; default: this controller's last command, zero "
           "after reset()).");
  m.def("simulate", &simulate, py::arg("scenario"), py::arg("controller"), py::arg("seconds"), py::arg("seed"),
        "Runs `controller` in closed loop for `seconds` (one episode) from `seed` in C++; the telemetry as arrays.");
}

}  // namespace aorl::python
