/* aorl_rt.h: the C interface of the aorl real-time policy runtime, for embedding a trained policy in an existing
 * real-time controller (C or C++). Link the static library aorl_rt and the C++ standard library (libstdc++).
 *
 * Life cycle:
 *   aorl_rt_open() / aorl_rt_open_memory()  set-up: read and check a runtime policy file, allocate everything
 *   aorl_rt_step()                          once per frame, in the real-time thread
 *   aorl_rt_reset()                         at the start of an episode (zeroes the LSTM memory)
 *   aorl_rt_close()
 * aorl_rt_step(), aorl_rt_reset(), aorl_rt_get_counters() and the size queries do not allocate, lock, make system
 * calls or fail; a handle is used by one thread at a time. No function lets a C++ exception escape.
 *
 * Units are those of the loop that trained the policy (aorl tip/tilt: observations in lambda/D, commands in rad RMS,
 * incremental). Fallback semantics and the file format: docs/runtime.md. */
#ifndef AORL_RT_H
#define AORL_RT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** The newest file format version this library reads and writes (2: policies with a command history, 3: with the
 *  command integral, 4: with an input memory, 5: with a skip path, 6: with an observation history, 7: linear
 *  policies, pseudo-open-loop inputs and episode segments; a policy of the
 *  paper's state is still written as version 1). */
#define AORL_RT_FORMAT_VERSION 7

/** An opened policy (opaque). */
typedef struct aorl_rt_policy aorl_rt_policy;

/** What aorl_rt_step() did; also its return value. */
enum aorl_rt_status {
  AORL_RT_OK = 0,                /**< The network's command. */
  AORL_RT_NONFINITE_INPUT = 1,   /**< A NaN/inf observation or previous command: fallback command returned. */
  AORL_RT_NONFINITE_OUTPUT = 2,  /**< The network produced NaN/inf: fallback command returned, state kept. */
  AORL_RT_SUPERVISED = 3,        /**< Observation out of supervise_limit: the integrator's command returned. */
  AORL_RT_BAD_ARGUMENT = -1      /**< A null pointer was passed; nothing was written. */
};

/** What a step returns on a non-finite input or output. */
enum aorl_rt_fallback {
  AORL_RT_FALLBACK_HOLD_LAST = 0,   /**< The last command returned (zero after a reset). */
  AORL_RT_FALLBACK_INTEGRATOR = 1,  /**< a_j = integrator_gain * command_per_observation * o_j (NaN o_j -> 0). */
  AORL_RT_FALLBACK_ZERO = 2         /**< Zero (holds an incremental corrector in place). */
};

/** Set-up options; fill with aorl_rt_default_options() and change what you need. */
typedef struct aorl_rt_options {
  int fallback;                   /**< enum aorl_rt_fallback; default AORL_RT_FALLBACK_HOLD_LAST. */
  float integrator_gain;          /**< Loop gain of the integrator fallback; default 0.3. */
  float command_per_observation;  /**< Command units per observation unit; default pi/2 (rad RMS per lambda/D). */
  float command_limit;            /**< Clamp of each command component; 0 (default) = the policy's own bound. */
  float supervise_limit;          /**< While some |o_j| exceeds this, return the integrator's command (integrator_gain,
                                       command_per_observation) until supervise_frames steps are back within it;
                                       0 (default) = off. */
  uint32_t supervise_frames;      /**< In-range steps before the network's command again; default 10. */
} aorl_rt_options;

/** Fault and step counts since opening or aorl_rt_reset_counters(). */
typedef struct aorl_rt_counters {
  uint64_t steps;                  /**< aorl_rt_step() calls. */
  uint64_t nonfinite_inputs;       /**< Steps that returned AORL_RT_NONFINITE_INPUT. */
  uint64_t nonfinite_outputs;      /**< Steps that returned AORL_RT_NONFINITE_OUTPUT. */
  uint64_t clamped;                /**< Steps where a command component was clamped. */
  uint64_t consecutive_fallbacks;  /**< Fallback steps since the last AORL_RT_OK. */
  uint64_t supervised;             /**< Steps that returned AORL_RT_SUPERVISED. */
  uint64_t takeovers;              /**< Times the supervisor took the loop from the network. */
} aorl_rt_counters;

/** Fills *options with the defaults. */
void aorl_rt_default_options(aorl_rt_options* options);

/** Opens a runtime policy file (written by `aorl export`). options may be NULL (defaults). On failure returns NULL
 *  and, when error is not NULL, writes a NUL-terminated message of at most error_size bytes naming the file and the
 *  problem (not a policy file, truncated, corrupt, newer format version, invalid options). */
aorl_rt_policy* aorl_rt_open(const char* path, const aorl_rt_options* options, char* error, size_t error_size);

/** As aorl_rt_open, from the file's bytes in memory (copied; the buffer may be freed afterwards). */
aorl_rt_policy* aorl_rt_open_memory(const void* data, size_t size, const aorl_rt_options* options, char* error,
                                    size_t error_size);

/** Frees a policy; NULL is ignored. */
void aorl_rt_close(aorl_rt_policy* policy);

/** One frame: observation [observation_size], previous_command [action_size] (the command applied at the previous
 *  frame, zero at the first), command [action_size] out, clamped to +-aorl_rt_command_limit(). Returns an
 *  enum aorl_rt_status. A policy with a command history (format version 2) keeps the older commands itself, one
 *  with the command integral (version 3) their sum since the reset. */
int aorl_rt_step(aorl_rt_policy* policy, const float* observation, const float* previous_command, float* command);

/** Zeroes the LSTM state and the held command (counters are kept). */
void aorl_rt_reset(aorl_rt_policy* policy);

/** Copies the counters into *counters. */
void aorl_rt_get_counters(const aorl_rt_policy* policy, aorl_rt_counters* counters);

/** Zeroes the counters. */
void aorl_rt_reset_counters(aorl_rt_policy* policy);

/** Sizes of the opened policy (0 for NULL). */
int aorl_rt_observation_size(const aorl_rt_policy* policy);
int aorl_rt_action_size(const aorl_rt_policy* policy);
int aorl_rt_lstm_size(const aorl_rt_policy* policy);
int aorl_rt_hidden_size(const aorl_rt_policy* policy);
/** How many past commands the policy's state holds, k (1 for the paper's state and every format version 1 file; the
 *  caller passes only a_{t-1} either way). 0 for NULL. */
int aorl_rt_command_history(const aorl_rt_policy* policy);
/** 1 if the policy's state also holds the sum of its commands since the reset (format version 3; kept by the policy,
 *  the caller passes only a_{t-1}), else 0 (also for NULL). */
int aorl_rt_command_integral(const aorl_rt_policy* policy);
/** The k-th time constant (frames) of the policy's input memory, the averages of its observations and command sum
 *  that its state also holds (format version 4; kept by the policy); 0 for k out of range, a policy without one, or
 *  NULL. */
int aorl_rt_input_memory(const aorl_rt_policy* policy, int k);
/** How many observations the policy's state holds, k (o_t .. o_{t-k+1}; format version 6, the older ones kept by the
 *  policy; 1 otherwise). 0 for NULL. */
int aorl_rt_observation_history(const aorl_rt_policy* policy);

/** The clamp of command component j, command units (0 for NULL or j out of range). */
float aorl_rt_command_limit(const aorl_rt_policy* policy, int j);

/** Which instructions the step runs with on this CPU, e.g. "x86-64-v4 (AVX-512), chosen at load time". */
const char* aorl_rt_instruction_set(void);

/** The policy file's description text (architecture and provenance); "" for NULL. Valid until aorl_rt_close. */
const char* aorl_rt_description(const aorl_rt_policy* policy);

#ifdef __cplusplus
}
#endif

#endif /* AORL_RT_H */
