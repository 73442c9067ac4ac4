/* rt_embed: how an existing real-time controller embeds an aorl policy through the C API.
 *
 *   rt_embed POLICY.aorlrt [FRAMES]
 *
 * Opens the policy, then runs FRAMES frames (default 1000) of a toy tip/tilt loop in the aorl ordering: at frame t
 * the controller reads the observation o_t, passes it with the command applied at the previous frame, and the
 * command reaches the corrector after a lag of 3 frames. One observation is made NaN to show the fallback. Prints
 * the sizes, the last command and the counters; exits 0 on success, 1 if the file cannot be opened. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aorl/rt/aorl_rt.h"

#define LAG 3

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s POLICY.aorlrt [FRAMES]\n", argv[0]);
    return 2;
  }
  const long frames = argc > 2 ? atol(argv[2]) : 1000;

  /* Set-up, outside the real-time loop: open the file, choose the fallback. */
  aorl_rt_options options;
  aorl_rt_default_options(&options);
  options.fallback = AORL_RT_FALLBACK_INTEGRATOR;
  options.integrator_gain = 0.3f;
  char error[512];
  aorl_rt_policy* policy = aorl_rt_open(argv[1], &options, error, sizeof error);
  if (!policy) {
    fprintf(stderr, "rt_embed: %s\n", error);
    return 1;
  }
  const int n_obs = aorl_rt_observation_size(policy);
  const int n_act = aorl_rt_action_size(policy);
  if (n_obs != 2 || n_act != 2) {
    fprintf(stderr, "rt_embed: this example drives a tip/tilt loop (2 observations, 2 commands), got %d and %d\n",
            n_obs, n_act);
    aorl_rt_close(policy);
    return 1;
  }
  printf("policy: %s\n", aorl_rt_description(policy));
  printf("instructions: %s\n", aorl_rt_instruction_set());
  printf("sizes: obs=%d act=%d hist=%d lstm=%d fc=%d limit=%g\n", n_obs, n_act, aorl_rt_command_history(policy),
         aorl_rt_lstm_size(policy), aorl_rt_hidden_size(policy), (double)aorl_rt_command_limit(policy, 0));

  /* The real-time loop: a 13 Hz / 11 Hz vibration at 1 kHz, corrector in rad RMS, residual in lambda/D. */
  float observation[2], previous[2] = {0.0f, 0.0f}, command[2] = {0.0f, 0.0f};
  float pending[LAG][2];
  float corrector[2] = {0.0f, 0.0f};
  memset(pending, 0, sizeof pending);
  const double pi = 3.14159265358979323846, rad_per_lambda_d = pi / 2.0;
  int fallbacks = 0;
  for (long t = 0; t < frames; ++t) {
    const double time_s = (double)t / 1000.0;
    observation[0] = (float)(0.5 * sin(2.0 * pi * 13.0 * time_s) - corrector[0] / rad_per_lambda_d);
    observation[1] = (float)(0.5 * sin(2.0 * pi * 11.0 * time_s + 1.0) - corrector[1] / rad_per_lambda_d);
    if (t == frames / 2) observation[0] = NAN; /* a glitched sensor frame */

    const int status = aorl_rt_step(policy, observation, previous, command);
    if (status < 0) {
      fprintf(stderr, "rt_embed: bad arguments to aorl_rt_step\n");
      aorl_rt_close(policy);
      return 1;
    }
    if (status != AORL_RT_OK) ++fallbacks;

    /* Apply: the command computed now moves the corrector LAG frames later. */
    for (int j = 0; j < 2; ++j) {
      pending[t % LAG][j] = command[j];
      corrector[j] += pending[(t + 1) % LAG][j];
      previous[j] = command[j];
    }
  }

  aorl_rt_counters counters;
  aorl_rt_get_counters(policy, &counters);
  printf("last command: %.6f %.6f\n", (double)command[0], (double)command[1]);
  printf("counters: steps=%llu nonfinite_inputs=%llu nonfinite_outputs=%llu clamped=%llu fallbacks_seen=%d\n",
         (unsigned long long)counters.steps, (unsigned long long)counters.nonfinite_inputs,
         (unsigned long long)counters.nonfinite_outputs, (unsigned long long)counters.clamped, fallbacks);
  aorl_rt_close(policy);
  return 0;
}
