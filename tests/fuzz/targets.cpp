// The fuzz targets of the LibTorch-free readers: scenario TOML, replay CSV and FITS, the runtime model through the C
// API, and ImageStreamIO stream files.

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include <Eigen/Core>

#include "aorl/config/scenario.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"
#include "aorl/disturbance/sources.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/stream.hpp"
#include "aorl/rt/aorl_rt.h"
#include "aorl/rt/model.hpp"
#include "fuzz.hpp"

namespace aorl::fuzz {

#ifdef AORL_HAVE_TORCH
std::vector<Target> rl_targets();  // fuzz_rl.cpp
#endif

namespace fs = std::filesystem;

std::vector<std::uint8_t> bytes_of(const std::string& text) { return {text.begin(), text.end()}; }

const std::string& scratch_dir() {
  static const std::string dir = [] {
    const fs::path d = fs::temp_directory_path() / ("aorl_fuzz_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d.string();
  }();
  return dir;
}

namespace {

void write_file(const fs::path& file, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

std::vector<std::uint8_t> read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// ---------------------------------------------------------------------------------------------------------------
// Scenario TOML: parse, write the resolved scenario and parse that again (the dump must load).

void run_scenario(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  config::Scenario s;
  try {
    s = config::parse_scenario(text, "fuzz.toml", scratch_dir());
  } catch (const Error&) {
    return;
  }
  // A scenario that loads writes a dump that loads to the same dump.
  const std::string dump = config::to_toml(s);
  const config::Scenario again = config::parse_scenario(dump, "fuzz-dump.toml", scratch_dir());
  if (config::to_toml(again) != dump) throw std::logic_error("the resolved scenario does not round-trip");
}

std::vector<std::vector<std::uint8_t>> scenario_seeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  for (const std::string& name : config::preset_names()) seeds.push_back(bytes_of(config::preset_toml(name)));
  return seeds;
}

// ---------------------------------------------------------------------------------------------------------------
// Replay recordings: read, then replay at 1 kHz.

void run_replay_file(const fs::path& file, const std::uint8_t* data, std::size_t size) {
  write_file(file, data, size);
  try {
    disturbance::Replay replay({.file = file, .scale = 1.0, .remove_mean = true, .random_start = true});
    Rng rng = RandomStreams(1).stream("disturbance");
    replay.reset(rng, 16, 1000.0);
    Eigen::VectorXd out = Eigen::VectorXd::Zero(2);
    for (std::size_t k = 0; k < 16; ++k) replay.add_to(k, out);
    if (!out.allFinite()) throw std::logic_error("a replay gave a non-finite disturbance");
  } catch (const Error&) {
  }
}

void run_replay_csv(const std::uint8_t* data, std::size_t size) {
  run_replay_file(fs::path(scratch_dir()) / "fuzz.csv", data, size);
}

void run_replay_fits(const std::uint8_t* data, std::size_t size) {
  run_replay_file(fs::path(scratch_dir()) / "fuzz.fits", data, size);
}

std::string csv_text(int rows, double rate_hz) {
  std::string text = "t_s,x,y\n";
  for (int k = 0; k < rows; ++k) text += fmt::format("{:.6f},{:.6g},{:.6g}\n", k / rate_hz, std::sin(0.1 * k), 0.5 * k);
  return text;
}

std::vector<std::vector<std::uint8_t>> replay_csv_seeds() {
  return {bytes_of(csv_text(20, 1000.0)), bytes_of("x,y\n1,2\n3,4\n5,6\n"), bytes_of("# comment\n1,2\n3,4\n"),
          bytes_of("date,tip,tilt,flag\n2017-01-01,1.5,2.5,ok\nday2,3,4,bad\n")};
}

std::vector<std::vector<std::uint8_t>> replay_fits_seeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  const fs::path file = fs::path(scratch_dir()) / "seed.fits";
  Eigen::MatrixXd table(12, 3);
  for (int k = 0; k < 12; ++k) table.row(k) << k * 1e-3, std::sin(0.2 * k), std::cos(0.2 * k);
  io::write_fits_table(file, {"t_s", "x", "y"}, table);
  seeds.push_back(read_file(file));
  io::write_fits_table(file, {"tip", "tilt"}, table.rightCols(2));
  seeds.push_back(read_file(file));
  fs::remove(file);
  return seeds;
}

// ---------------------------------------------------------------------------------------------------------------
// The runtime model through the C API: open from memory and, if it opens, step it.

void run_rt_model(const std::uint8_t* data, std::size_t size) {
  char error[256];
  aorl_rt_policy* p = aorl_rt_open_memory(data, size, nullptr, error, sizeof error);
  if (p == nullptr) return;
  const auto obs = static_cast<std::size_t>(aorl_rt_observation_size(p));
  const auto act = static_cast<std::size_t>(aorl_rt_action_size(p));
  std::vector<float> o(obs, 0.1f), previous(act, 0.0f), command(act, 0.0f);
  for (int k = 0; k < 4; ++k) {
    aorl_rt_step(p, o.data(), previous.data(), command.data());
    previous = command;
  }
  aorl_rt_close(p);
}

std::vector<std::vector<std::uint8_t>> rt_model_seeds() {
  using rt::Gate;
  std::vector<std::vector<std::uint8_t>> seeds;
  seeds.push_back(rt::encode(rt::random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1)));
  seeds.push_back(rt::encode(rt::random_model(2, 2, 4, 3, Gate::kSigmoid, 0.5f, 2, 3)));
  seeds.push_back(rt::encode(rt::random_model(2, 2, 3, 2, Gate::kHardSigmoidTorch, 1.0f, 3, 2, true, {4, 16})));
  return seeds;
}

// ---------------------------------------------------------------------------------------------------------------
// ImageStreamIO stream files: open, inspect, read, write, wait.

void run_stream(const std::uint8_t* data, std::size_t size) {
  static const bool folder_set = [] { return ::setenv("MILK_SHM_DIR", scratch_dir().c_str(), 1) == 0; }();
  (void)folder_set;
  write_file(lab::Stream::path_of("fuzz"), data, size);
  try {
    lab::Stream s = lab::Stream::open("fuzz");
    const lab::StreamInfo info = s.info();
    (void)info;
    std::vector<double> values(std::min<std::size_t>(s.frame_elements(), 4096));
    s.read(values, 4);
    s.write(values);
    s.wait_for_update(s.cnt0(), std::chrono::nanoseconds(0));
    s.flush_semaphore();
    std::vector<std::byte> raw(64);
    s.read_bytes(raw, 4);
  } catch (const Error&) {
  }
}

std::vector<std::vector<std::uint8_t>> stream_seeds() {
  static const bool folder_set = [] { return ::setenv("MILK_SHM_DIR", scratch_dir().c_str(), 1) == 0; }();
  (void)folder_set;
  std::vector<std::vector<std::uint8_t>> seeds;
  const std::vector<lab::StreamSpec> specs{{"seed", {2, 1}, lab::DataType::f32},
                                           {"seed", {3}, lab::DataType::u8, 2, 2},
                                           {"seed", {2, 2, 3}, lab::DataType::i16, 1, 0, true},
                                           {"seed", {2}, lab::DataType::f64, 10, 1, false, 3}};
  for (const lab::StreamSpec& spec : specs) {
    {
      lab::Stream s = lab::Stream::create(spec);
      s.write(std::vector<double>{1.0, 2.0});
    }
    seeds.push_back(read_file(lab::Stream::path_of("seed")));
  }
  lab::Stream::remove("seed");
  return seeds;
}

}  // namespace

const std::vector<Target>& targets() {
  static const std::vector<Target> all = [] {
    std::vector<Target> t{
        {"scenario", run_scenario, scenario_seeds,
         {"[loop]", "[optics]", "[sensor]", "[[disturbance.vibration]]", "[disturbance.replay]", "=", "\"", "\n",
          "1e300", "-1", "nan", "inf", "0", "2147483648", "9223372036854775807", "[", "]", "{", "}", ",", "'''",
          "rate_hz", "pupil_samples", "amplitude", "file", "axis = \"x\"", "true"}},
        {"replay_csv", run_replay_csv, replay_csv_seeds,
         {",", "\n", "\r\n", "#", "t_s", "x", "y", "nan", "inf", "-0", "1e308", "1e-320", "\"", " ", "+", "0.001"}},
        {"replay_fits", run_replay_fits, replay_fits_seeds,
         {"NAXIS   = ", "NAXIS1  = ", "NAXIS2  = ", "BITPIX  = ", "TFORM1  = ", "TTYPE1  = ", "XTENSION", "END",
          "'1D      '", "2880", "-1", "999999999"}},
        {"rt_model", run_rt_model, rt_model_seeds, {}},
        {"stream", run_stream, stream_seeds, {"2.00", "1.04"}},
    };
#ifdef AORL_HAVE_TORCH
    for (Target& r : rl_targets()) t.push_back(std::move(r));
#endif
    return t;
  }();
  return all;
}

}  // namespace aorl::fuzz
