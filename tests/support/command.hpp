#pragma once
// Running a program as a user would, from any test executable: its exit status and its output.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace aorl::test_support {

struct CommandResult {
  int status = -1;     ///< Exit status, -1 if the program could not be run or did not exit normally.
  std::string output;  ///< Standard output and standard error.
};

/// Runs `program args` through the shell (standard error merged into the output).
inline CommandResult run_command(const std::string& program, const std::string& args) {
  const std::string command = program + " " + args + " 2>&1";
  CommandResult r;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe)) r.output += buffer.data();
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

#ifdef AORL_BINARY
/// Runs the aorl tool built with the tests.
inline CommandResult run_aorl(const std::string& args) { return run_command(AORL_BINARY, args); }
#endif

}  // namespace aorl::test_support
