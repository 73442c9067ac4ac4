// The C interface (aorl_rt.h) over aorl::rt::Policy. Every entry point catches everything: no C++ exception crosses
// into C.

#include "aorl/rt/aorl_rt.h"

#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

#include "aorl/rt/kernel.hpp"
#include "aorl/rt/model.hpp"
#include "aorl/rt/policy.hpp"

struct aorl_rt_policy {
  aorl::rt::Policy policy;
  std::string description;
};

static_assert(static_cast<int>(aorl::rt::Status::kOk) == AORL_RT_OK);
static_assert(static_cast<int>(aorl::rt::Status::kNonFiniteInput) == AORL_RT_NONFINITE_INPUT);
static_assert(static_cast<int>(aorl::rt::Status::kNonFiniteOutput) == AORL_RT_NONFINITE_OUTPUT);
static_assert(static_cast<int>(aorl::rt::Status::kSupervised) == AORL_RT_SUPERVISED);
static_assert(static_cast<int>(aorl::rt::Fallback::kHoldLast) == AORL_RT_FALLBACK_HOLD_LAST);
static_assert(static_cast<int>(aorl::rt::Fallback::kIntegrator) == AORL_RT_FALLBACK_INTEGRATOR);
static_assert(static_cast<int>(aorl::rt::Fallback::kZero) == AORL_RT_FALLBACK_ZERO);
static_assert(aorl::rt::kFormatVersion == AORL_RT_FORMAT_VERSION);

namespace {

void set_error(char* error, size_t size, const char* message) {
  if (error && size > 0) std::snprintf(error, size, "%s", message);
}

aorl::rt::Options to_options(const aorl_rt_options* o) {
  aorl::rt::Options out;
  if (!o) return out;
  if (o->fallback < AORL_RT_FALLBACK_HOLD_LAST || o->fallback > AORL_RT_FALLBACK_ZERO) {
    throw aorl::rt::Error("aorl_rt_options.fallback = " + std::to_string(o->fallback) +
                          " is not an aorl_rt_fallback value (0, 1 or 2)");
  }
  out.fallback = static_cast<aorl::rt::Fallback>(o->fallback);
  out.integrator_gain = o->integrator_gain;
  out.command_per_observation = o->command_per_observation;
  out.command_limit = o->command_limit;
  out.supervise_limit = o->supervise_limit;
  out.supervise_frames = o->supervise_frames;
  return out;
}

template <typename Load>
aorl_rt_policy* open_with(Load&& load, const aorl_rt_options* options, char* error, size_t error_size) {
  try {
    const aorl::rt::Model model = load();
    auto* p = new aorl_rt_policy{aorl::rt::Policy(model, to_options(options)), model.description};
    set_error(error, error_size, "");
    return p;
  } catch (const std::exception& e) {
    set_error(error, error_size, e.what());
  } catch (...) {
    set_error(error, error_size, "unknown error");
  }
  return nullptr;
}

}  // namespace

extern "C" {

void aorl_rt_default_options(aorl_rt_options* options) {
  if (!options) return;
  const aorl::rt::Options d;
  options->fallback = static_cast<int>(d.fallback);
  options->integrator_gain = d.integrator_gain;
  options->command_per_observation = d.command_per_observation;
  options->command_limit = d.command_limit;
  options->supervise_limit = d.supervise_limit;
  options->supervise_frames = d.supervise_frames;
}

aorl_rt_policy* aorl_rt_open(const char* path, const aorl_rt_options* options, char* error, size_t error_size) {
  if (!path) {
    set_error(error, error_size, "aorl_rt_open: path is NULL");
    return nullptr;
  }
  return open_with([path] { return aorl::rt::load(path); }, options, error, error_size);
}

aorl_rt_policy* aorl_rt_open_memory(const void* data, size_t size, const aorl_rt_options* options, char* error,
                                    size_t error_size) {
  if (!data && size > 0) {
    set_error(error, error_size, "aorl_rt_open_memory: data is NULL");
    return nullptr;
  }
  return open_with(
      [data, size] {
        return aorl::rt::decode({static_cast<const std::uint8_t*>(data), size}, "<memory>");
      },
      options, error, error_size);
}

void aorl_rt_close(aorl_rt_policy* policy) { delete policy; }

int aorl_rt_step(aorl_rt_policy* policy, const float* observation, const float* previous_command, float* command) {
  if (!policy || !observation || !previous_command || !command) return AORL_RT_BAD_ARGUMENT;
  return static_cast<int>(policy->policy.step(observation, previous_command, command));
}

void aorl_rt_reset(aorl_rt_policy* policy) {
  if (policy) policy->policy.reset();
}

void aorl_rt_get_counters(const aorl_rt_policy* policy, aorl_rt_counters* counters) {
  if (!counters) return;
  *counters = {};
  if (!policy) return;
  const aorl::rt::Counters& c = policy->policy.counters();
  counters->steps = c.steps;
  counters->nonfinite_inputs = c.nonfinite_inputs;
  counters->nonfinite_outputs = c.nonfinite_outputs;
  counters->clamped = c.clamped;
  counters->consecutive_fallbacks = c.consecutive_fallbacks;
  counters->supervised = c.supervised;
  counters->takeovers = c.takeovers;
}

void aorl_rt_reset_counters(aorl_rt_policy* policy) {
  if (policy) policy->policy.reset_counters();
}

int aorl_rt_observation_size(const aorl_rt_policy* policy) {
  return policy ? static_cast<int>(policy->policy.observation_size()) : 0;
}
int aorl_rt_action_size(const aorl_rt_policy* policy) {
  return policy ? static_cast<int>(policy->policy.action_size()) : 0;
}
int aorl_rt_lstm_size(const aorl_rt_policy* policy) {
  return policy ? static_cast<int>(policy->policy.lstm_size()) : 0;
}
int aorl_rt_hidden_size(const aorl_rt_policy* policy) {
  return policy ? static_cast<int>(policy->policy.hidden_size()) : 0;
}
int aorl_rt_command_history(const aorl_rt_policy* policy) {
  return policy ? static_cast<int>(policy->policy.command_history()) : 0;
}
int aorl_rt_observation_history(const aorl_rt_policy* policy) {
  return policy ? static_cast<int>(policy->policy.observation_history()) : 0;
}
int aorl_rt_command_integral(const aorl_rt_policy* policy) {
  return policy && policy->policy.command_integral() ? 1 : 0;
}
int aorl_rt_input_memory(const aorl_rt_policy* policy, int k) {
  if (!policy || k < 0 || k >= static_cast<int>(policy->policy.input_memory().size())) return 0;
  return static_cast<int>(policy->policy.input_memory()[static_cast<std::size_t>(k)]);
}

float aorl_rt_command_limit(const aorl_rt_policy* policy, int j) {
  if (!policy || j < 0 || j >= static_cast<int>(policy->policy.action_size())) return 0.0f;
  return policy->policy.command_limit(static_cast<std::uint32_t>(j));
}

const char* aorl_rt_instruction_set(void) { return aorl::rt::detail::instruction_set(); }

const char* aorl_rt_description(const aorl_rt_policy* policy) { return policy ? policy->description.c_str() : ""; }

}  // extern "C"
