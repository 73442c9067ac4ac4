#pragma once
// Errors of the set-up regime: configuration, files and bad input. They carry enough context (file, key, value) for
// a user to fix the input without reading the code. The simulation step and the real-time path never throw.

#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace aorl {

/// An error in configuration, input files or command-line arguments, with a message that names what to fix.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws aorl::Error with a fmt-formatted message.
template <typename... Args>
[[noreturn]] void fail(fmt::format_string<Args...> format, Args&&... args) {
  throw Error(fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace aorl
