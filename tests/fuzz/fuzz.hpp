#pragma once
// Fuzz targets for every reader of outside bytes, and the seeded mutation driver that runs them (fuzz_main.cpp).
//
// A target takes any bytes and must return normally: a bad input is an aorl::Error (or aorl::rt::Error, or a NULL
// from the C API) that the target catches, never a crash, a hang, another exception or a sanitizer report. The
// signature is libFuzzer's, so a target also links into a libFuzzer build.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace aorl::fuzz {

/// One fuzz target: its name, the function run on each input, the inputs mutation starts from, and tokens that
/// mutations insert (keys, separators, special numbers).
struct Target {
  std::string name;
  void (*run)(const std::uint8_t* data, std::size_t size);
  std::vector<std::vector<std::uint8_t>> (*seeds)();
  std::vector<std::string> tokens;
};

/// Every target of this build.
const std::vector<Target>& targets();

/// Bytes of a string, for seeds.
std::vector<std::uint8_t> bytes_of(const std::string& text);

/// A folder for the files targets write their input to (readers of files are fuzzed through real files), private to
/// this process.
const std::string& scratch_dir();

}  // namespace aorl::fuzz
