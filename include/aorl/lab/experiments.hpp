#pragma once
// The pieces of the paper's lab experiments (section 4) that run on the emulator: starting the emulator as a separate
// process, the integrator's gain search on any environment (a bench included), and the scenarios of the varying-
// vibration frequency sweep (section 4.3: a fixed amplitude, one frequency per run of 2000 frames).

#include <sys/types.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "aorl/config/scenario.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::lab {

/// The running program's own executable (/proc/self/exe), to start `aorl bench-emulator` from aorl itself.
std::filesystem::path current_executable();

/// A child process running `binary args...` with its standard output and error in `log`. Stopped (SIGTERM, then
/// SIGKILL after a grace period) by stop() or the destructor.
class ChildProcess {
 public:
  ChildProcess(const std::filesystem::path& binary, const std::vector<std::string>& args,
               const std::filesystem::path& log);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  /// Whether the child is still running.
  bool running();

  /// Stops the child: SIGTERM, up to `grace_s` to exit, then SIGKILL. Returns its exit status (128 + signal if killed
  /// by one), or the status it had already exited with.
  int stop(double grace_s = 5.0);

  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
};

/// The scenario of one point of the varying-vibration sweep: `base` with its disturbances replaced by one x vibration
/// of `frequency_hz` and peak `amplitude_lambda_d` (none at 0 Hz: the bench's own noise, as in the paper), and one
/// episode of `frames` frames.
config::Scenario sweep_scenario(const config::Scenario& base, double frequency_hz, double amplitude_lambda_d,
                                int frames);

/// Frequencies "start:stop:step" (inclusive, rounded to 1e-9) or a comma list "0,0.5,1"; throws aorl::Error.
std::vector<double> parse_frequencies(const std::string& text);

}  // namespace aorl::lab
