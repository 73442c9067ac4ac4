#pragma once
// The check of every --seed option.

#include <cerrno>
#include <cstdlib>
#include <string>

#include <CLI/CLI.hpp>

namespace aorl::cli {

/// A seed is a decimal integer in [0, 2^64 - 1]. Without this check CLI11 reads "-1" and "1e23" (and any value past
/// 2^64 - 1) as the same seed 2^64 - 1, so runs that were meant to differ would share one realization.
inline const CLI::Validator kSeedCheck(
    [](std::string& text) -> std::string {
      const std::string what = "'" + text + "' is not a seed: a decimal integer from 0 to 18446744073709551615";
      if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) return what;
      errno = 0;
      std::strtoull(text.c_str(), nullptr, 10);
      return errno == ERANGE ? what : std::string();
    },
    "SEED");

}  // namespace aorl::cli
