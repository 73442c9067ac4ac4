#include "aorl/lab/experiments.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <thread>

#include "aorl/core/error.hpp"

namespace aorl::lab {

std::filesystem::path current_executable() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) fail("cannot find the running executable (/proc/self/exe): {}", ec.message());
  return p;
}

ChildProcess::ChildProcess(const std::filesystem::path& binary, const std::vector<std::string>& args,
                           const std::filesystem::path& log) {
  // Everything the child needs is prepared before fork().
  std::vector<std::string> owned;
  owned.push_back(binary.string());
  owned.insert(owned.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : owned) argv.push_back(a.data());
  argv.push_back(nullptr);
  if (log.has_parent_path()) std::filesystem::create_directories(log.parent_path());
  const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (out < 0) fail("{}: cannot open the log of {}", log.string(), binary.string());
  pid_ = ::fork();
  if (pid_ < 0) {
    ::close(out);
    fail("cannot start {}: fork failed", binary.string());
  }
  if (pid_ == 0) {
    ::dup2(out, 1);
    ::dup2(out, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(out);
}

ChildProcess::~ChildProcess() { stop(); }

bool ChildProcess::running() {
  if (pid_ <= 0) return false;
  int status = 0;
  if (::waitpid(pid_, &status, WNOHANG) == pid_) {
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    pid_ = -1;
    return false;
  }
  return true;
}

int ChildProcess::stop(double grace_s) {
  if (!running()) return status_;
  ::kill(pid_, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (!running()) return status_;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(pid_, SIGKILL);
  int status = 0;
  ::waitpid(pid_, &status, 0);
  status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  pid_ = -1;
  return status_;
}

config::Scenario sweep_scenario(const config::Scenario& base, double frequency_hz, double amplitude_lambda_d,
                                int frames) {
  config::Scenario s = base;
  s.disturbance = config::DisturbanceParams{};
  if (frequency_hz > 0.0 && amplitude_lambda_d > 0.0) {
    disturbance::VibrationParams v;
    v.axis = 0;
    v.frequency_hz = frequency_hz;
    v.amplitude = amplitude_lambda_d;
    s.disturbance.vibration.push_back(v);
  }
  s.loop.episode_length = frames;
  s.name = base.name + "-sweep";
  s.description = fmt::format("{}: one x vibration of {} Hz, {} lambda/D peak, {} frames", base.name, frequency_hz,
                              amplitude_lambda_d, frames);
  return s;
}

std::vector<double> parse_frequencies(const std::string& text) {
  auto number = [&](const std::string& part) {
    try {
      std::size_t used = 0;
      const double v = std::stod(part, &used);
      if (used != part.size() || !std::isfinite(v) || v < 0.0) throw std::invalid_argument(part);
      return v;
    } catch (const std::exception&) {
      fail("--frequencies '{}': '{}' is not a frequency >= 0 (give start:stop:step or a list a,b,c)", text, part);
    }
  };
  std::vector<double> out;
  if (text.find(':') != std::string::npos) {
    std::vector<std::string> parts;
    std::stringstream ss(text);
    for (std::string p; std::getline(ss, p, ':');) parts.push_back(p);
    if (parts.size() != 3) fail("--frequencies '{}': expected start:stop:step", text);
    const double start = number(parts[0]), stop = number(parts[1]), step = number(parts[2]);
    if (step <= 0.0 || stop < start) fail("--frequencies '{}': need step > 0 and stop >= start", text);
    for (int i = 0; start + i * step <= stop + 1e-9; ++i) out.push_back(std::round((start + i * step) * 1e9) / 1e9);
  } else {
    std::stringstream ss(text);
    for (std::string p; std::getline(ss, p, ',');) out.push_back(number(p));
  }
  if (out.empty()) fail("--frequencies '{}': no frequency", text);
  return out;
}

}  // namespace aorl::lab
