// aorl.rt.Policy: the real-time runtime through its C interface (include/aorl/rt/aorl_rt.h), float32 arrays in and
// out, exactly what an embedding real-time controller calls.

#include <array>
#include <cstring>
#include <string>

#include <fmt/format.h>

#include "aorl/core/error.hpp"
#include "bindings.hpp"
#ifdef AORL_PYTHON_RT
#include "aorl/rt/aorl_rt.h"
#endif

namespace aorl::python {

#ifdef AORL_PYTHON_RT
namespace {

const char* status_name(int status) {
  switch (status) {
    case AORL_RT_OK: return "ok";
    case AORL_RT_NONFINITE_INPUT: return "nonfinite_input";
    case AORL_RT_NONFINITE_OUTPUT: return "nonfinite_output";
    case AORL_RT_SUPERVISED: return "supervised";
    default: return "bad_argument";
  }
}

int parse_fallback(const std::string& name) {
  if (name == "hold_last") return AORL_RT_FALLBACK_HOLD_LAST;
  if (name == "integrator") return AORL_RT_FALLBACK_INTEGRATOR;
  if (name == "zero") return AORL_RT_FALLBACK_ZERO;
  throw py::value_error(fmt::format("fallback \"{}\": expected hold_last, integrator or zero", name));
}

// A float32 C-contiguous copy of `value`, checked to be a 1-D array of `size` real numbers (NaN allowed: the runtime
// counts it and returns its fallback command).
py::array_t<float> floats(py::handle value, int size, const char* what) {
  Eigen::VectorXd v(size);
  read_vector(value, size, what, false, v);
  py::array_t<float> out(size);
  for (int i = 0; i < size; ++i) out.mutable_data()[i] = static_cast<float>(v[i]);
  return out;
}

class RtPolicy {
 public:
  RtPolicy(const std::string& path, const std::string& fallback, float integrator_gain, float command_limit,
           float supervise_limit, std::uint32_t supervise_frames) {
    aorl_rt_options options;
    aorl_rt_default_options(&options);
    options.fallback = parse_fallback(fallback);
    options.integrator_gain = integrator_gain;
    options.command_limit = command_limit;
    options.supervise_limit = supervise_limit;
    options.supervise_frames = supervise_frames;
    std::array<char, 1024> error{};
    policy_ = aorl_rt_open(path.c_str(), &options, error.data(), error.size());
    if (!policy_) throw_error(error.data());
    observation_size_ = aorl_rt_observation_size(policy_);
    action_size_ = aorl_rt_action_size(policy_);
  }
  RtPolicy(const RtPolicy&) = delete;
  RtPolicy& operator=(const RtPolicy&) = delete;
  ~RtPolicy() { aorl_rt_close(policy_); }

  py::array_t<float> step(py::handle observation, py::handle previous) {
    const py::array_t<float> o = floats(observation, observation_size_, "observation");
    py::array_t<float> p = previous.is_none() ? py::array_t<float>(action_size_) : floats(previous, action_size_,
                                                                                           "previous_command");
    if (previous.is_none()) std::fill_n(p.mutable_data(), action_size_, 0.0f);
    py::array_t<float> command(action_size_);
    status_ = aorl_rt_step(policy_, o.data(), p.data(), command.mutable_data());
    return command;
  }

  void reset() { aorl_rt_reset(policy_); }

  py::dict counters() const {
    aorl_rt_counters c;
    aorl_rt_get_counters(policy_, &c);
    py::dict d;
    d["steps"] = c.steps;
    d["nonfinite_inputs"] = c.nonfinite_inputs;
    d["nonfinite_outputs"] = c.nonfinite_outputs;
    d["clamped"] = c.clamped;
    d["consecutive_fallbacks"] = c.consecutive_fallbacks;
    d["supervised"] = c.supervised;
    d["takeovers"] = c.takeovers;
    return d;
  }

  void reset_counters() { aorl_rt_reset_counters(policy_); }
  const char* status() const { return status_name(status_); }
  int observation_size() const { return observation_size_; }
  int action_size() const { return action_size_; }
  int lstm_size() const { return aorl_rt_lstm_size(policy_); }
  int hidden_size() const { return aorl_rt_hidden_size(policy_); }
  int command_history() const { return aorl_rt_command_history(policy_); }
  int observation_history() const { return aorl_rt_observation_history(policy_); }
  std::string description() const { return aorl_rt_description(policy_); }
  py::array_t<float> command_limit() const {
    py::array_t<float> out(action_size_);
    for (int j = 0; j < action_size_; ++j) out.mutable_data()[j] = aorl_rt_command_limit(policy_, j);
    return out;
  }

 private:
  [[noreturn]] static void throw_error(const char* message);

  aorl_rt_policy* policy_ = nullptr;
  int observation_size_ = 0, action_size_ = 0;
  int status_ = AORL_RT_OK;
};

void RtPolicy::throw_error(const char* message) { throw aorl::Error(message); }  // aorl.Error in Python

}  // namespace
#endif

void bind_runtime(py::module_& m) {
  py::module_ rt = m.def_submodule("rt", "The real-time policy runtime through its C API (aorl_rt.h).");
#ifdef AORL_PYTHON_RT
  py::class_<RtPolicy>(rt, "Policy",
                       "A runtime policy file (policy.aorlrt, written by `aorl export`) opened with aorl_rt_open().\n\n"
                       "step(observation, previous_command=None) -> command: one frame, float32 arrays (observation "
                       "in lambda/D, commands in rad RMS, incremental); the step's outcome is in `status` and the "
                       "fault counts in `counters`. Non-finite inputs are not an error: the runtime returns its "
                       "fallback command and counts them, as on the real-time machine.")
      .def(py::init<const std::string&, const std::string&, float, float, float, std::uint32_t>(), py::arg("path"),
           py::arg("fallback") = "hold_last", py::arg("integrator_gain") = 0.3f, py::arg("command_limit") = 0.0f,
           py::arg("supervise_limit") = 0.0f, py::arg("supervise_frames") = 10u)
      .def("step", &RtPolicy::step, py::arg("observation"), py::arg("previous_command") = py::none(),
           "One frame (aorl_rt_step): o_t and the command applied at the previous frame (zero if None) -> a_t.")
      .def("reset", &RtPolicy::reset, "Zeroes the LSTM state and the held command (aorl_rt_reset).")
      .def("reset_counters", &RtPolicy::reset_counters)
      .def_property_readonly("counters", &RtPolicy::counters, "Fault and step counts (aorl_rt_get_counters).")
      .def_property_readonly("status", &RtPolicy::status,
                             "What the last step did: ok, nonfinite_input, nonfinite_output or supervised.")
      .def_property_readonly("observation_size", &RtPolicy::observation_size)
      .def_property_readonly("action_size", &RtPolicy::action_size)
      .def_property_readonly("lstm_size", &RtPolicy::lstm_size)
      .def_property_readonly("hidden_size", &RtPolicy::hidden_size)
      .def_property_readonly("command_history", &RtPolicy::command_history)
      .def_property_readonly("observation_history", &RtPolicy::observation_history)
      .def_property_readonly("command_limit", &RtPolicy::command_limit, "Clamp of each command component, rad RMS.")
      .def_property_readonly("description", &RtPolicy::description);
  rt.def("instruction_set", &aorl_rt_instruction_set, "Which instructions the runtime's step uses on this CPU.");
  rt.attr("FORMAT_VERSION") = AORL_RT_FORMAT_VERSION;
#endif
}

}  // namespace aorl::python
