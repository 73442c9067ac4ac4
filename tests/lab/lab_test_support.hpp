#pragma once
// Shared pieces of the lab tests: a private stream folder per test, unique stream names, waiting for a forked child.

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include <gtest/gtest.h>

namespace aorl::lab::testing {

/// Points MILK_SHM_DIR at a fresh folder for the test and removes it afterwards, so tests never share streams.
class StreamFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           (std::string("aorl_lab_") + info->test_suite_name() + "_" + info->name() + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    ::setenv("MILK_SHM_DIR", dir_.c_str(), 1);
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  /// A stream name (or prefix) unique to this process; the folder is already the test's own.
  std::string unique(const std::string& stem) const { return stem + std::to_string(::getpid()) + "_"; }
  std::filesystem::path dir_;
};

/// Waits for a child to exit (up to `timeout`); returns its exit status, or -1 (the child is then killed).
inline int wait_child(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return -1;
}

}  // namespace aorl::lab::testing
