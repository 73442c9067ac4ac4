// The [bench] table: one list of keys (visit_bench), read by the reader, written by the writer, documented by the
// key lister, so that the three cannot disagree.

#include "aorl/lab/bench_config.hpp"

#include <cmath>
#include <limits>
#include <set>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "aorl/config/toml_reader.hpp"
#include "aorl/core/error.hpp"

namespace aorl::lab {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

template <typename V>
void visit_bench(V& v, BenchParams& p) {
  v.text("cog_stream", p.streams.cog, "Stream of the measured centre of gravity (x, y), written by the bench.");
  v.text("command_stream", p.streams.command,
         "Stream of the corrector position (x, y) written by aorl; may be a cacao DM channel such as dm00disp03.");
  v.text("truth_stream", p.streams.truth, "The emulator's true disturbance and residual per frame (optional).");
  v.text("reset_stream", p.streams.reset, "Episode requests to the emulator: [request id, seed] (optional).");
  v.text("image_stream", p.streams.image, "Camera image stream, written by the emulator if camera.image is set.");
  v.number("timeout_s", p.timeout_s, 1e-3, 3600.0, "A frame not received within this is a timeout, s.");
  v.number("connect_timeout_s", p.connect_timeout_s, 0.0, 86400.0, "Wait this long for the bench's streams, s.");
  v.number("max_outage_s", p.max_outage_s, 0.0, kInf,
           "Give up on a stalled bench after this and end the episode, s; 0 = wait for ever.");
  v.integer("settle_frames", p.settle_frames, 0, 10000, "Frames with the corrector at zero before each episode.");
  v.number("command_lambda_d_per_unit", p.command_lambda_d_per_unit, 0.0, kInf,
           "PSF shift per command-stream unit, lambda/D; 0 = slm.range_lambda_d.");
  v.number("cog_lambda_d_per_unit", p.cog_lambda_d_per_unit, 1e-12, kInf, "lambda/D per COG-stream unit.");
  v.text("telemetry_dir", p.telemetry_dir, "Write every episode's telemetry as FITS here; empty = no recording.");
  v.flag("zero_on_close", p.zero_on_close, "Set the corrector to zero when the environment closes normally.");
  v.table("slm", [&] {
    v.integer("pupil_pixels", p.slm.pupil_pixels, 2, 10000, "Pupil diameter on the SLM, pixels.");
    v.integer("levels", p.slm.levels, 2, 65536, "Gray levels (256 = 8-bit).");
    v.integer("window_min", p.slm.window_min, 0, 65535, "Lowest gray level used.");
    v.integer("window_max", p.slm.window_max, 1, 65535, "Highest gray level used.");
    v.number("range_lambda_d", p.slm.range_lambda_d, 1e-9, kInf,
             "PSF shift of the steepest ramp inside the window across the pupil (1 SLM unit), lambda/D.");
    v.number("nonlinearity", p.slm.nonlinearity, 0.0, 0.5, "Cubic bend of the phase response inside the window.");
    v.number("saturation_levels", p.slm.saturation_levels, 1e-3, 1e6,
             "Outside the window the response flattens within about this many gray levels.");
    v.number("response", p.slm.response, 1e-3, 1.0,
             "Fraction of a change the liquid crystal completes within one frame (1 = at once).");
  });
  v.table("delay", [&] {
    v.integer("min_frames", p.delay.min_frames, 1, 16, "Shortest loop delay, frames.");
    v.integer("max_frames", p.delay.max_frames, 1, 16, "Longest loop delay, frames (uniform in [min, max]).");
    v.number("dwell_frames", p.delay.dwell_frames, 1.0, 1e9,
             "Mean number of commands a drawn delay holds before the next draw (1 = every command draws), frames.");
  });
  v.table("camera", [&] {
    v.flag("image", p.camera.image, "Also write a camera image stream (the PSF core, for display only).");
    v.integer("image_pixels", p.camera.image_pixels, 2, 1024, "Image side, pixels.");
    v.integer("pixels_per_lambda_d", p.camera.pixels_per_lambda_d, 1, 64, "Image pixels per lambda/D.");
    v.number("read_noise", p.camera.read_noise, 0.0, kInf, "Gaussian noise per pixel, units of the PSF peak.");
  });
}

class Writer {
 public:
  toml::table root;
  Writer() { stack_.push_back(&root); }
  void text(const char* key, std::string& value, const char*) { stack_.back()->insert_or_assign(key, value); }
  void number(const char* key, double& value, double, double, const char*) {
    stack_.back()->insert_or_assign(key, value);
  }
  void integer(const char* key, int& value, int, int, const char*) {
    stack_.back()->insert_or_assign(key, static_cast<std::int64_t>(value));
  }
  void flag(const char* key, bool& value, const char*) { stack_.back()->insert_or_assign(key, value); }
  template <typename F>
  void table(const char* key, F&& body) {
    toml::table sub;
    stack_.push_back(&sub);
    body();
    stack_.pop_back();
    stack_.back()->insert_or_assign(key, std::move(sub));
  }

 private:
  std::vector<toml::table*> stack_;
};

class KeyLister {
 public:
  std::string out;
  void text(const char* key, std::string& value, const char* doc) { line(key, fmt::format("\"{}\"", value), doc); }
  void number(const char* key, double& value, double lo, double hi, const char* doc) {
    line(key, fmt::format("{}", value), fmt::format("{} [{}, {}]", doc, lo, hi));
  }
  void integer(const char* key, int& value, int lo, int hi, const char* doc) {
    line(key, fmt::format("{}", value), fmt::format("{} [{}, {}]", doc, lo, hi));
  }
  void flag(const char* key, bool& value, const char* doc) { line(key, value ? "true" : "false", doc); }
  template <typename F>
  void table(const char* key, F&& body) {
    prefix_.push_back(key);
    body();
    prefix_.pop_back();
  }

 private:
  void line(const char* key, const std::string& value, const std::string& doc) {
    std::string full = "bench.";
    for (const auto& p : prefix_) full += p + ".";
    out += fmt::format("{}{} = {}\n    {}\n", full, key, value, doc);
  }
  std::vector<std::string> prefix_;
};

}  // namespace

BenchParams parse_bench_params(const config::Scenario& scenario) {
  const std::string source = scenario.name.empty() ? std::string("scenario") : "scenario " + scenario.name;
  toml::table root;
  try {
    root = toml::parse(scenario.extra_toml, source);
  } catch (const toml::parse_error& e) {
    fail("{}: the module tables do not parse: {}", source, e.description());
  }
  const toml::node* node = root.get("bench");
  const toml::table* bench = nullptr;
  if (node) {
    bench = node->as_table();
    if (!bench) fail("{}: key 'bench' must be a table", source);
  }
  BenchParams p;
  config::TomlReader reader(bench, source, "bench", "aorl bench-emulator --keys");
  visit_bench(reader, p);
  reader.finish();

  // Relations between keys.
  if (p.slm.window_max <= p.slm.window_min) {
    fail("{}: key 'bench.slm.window_max' = {} must exceed bench.slm.window_min = {}", source, p.slm.window_max,
         p.slm.window_min);
  }
  if (p.slm.window_max >= p.slm.levels) {
    fail("{}: key 'bench.slm.window_max' = {} must be below bench.slm.levels = {}", source, p.slm.window_max,
         p.slm.levels);
  }
  if (p.delay.max_frames < p.delay.min_frames) {
    fail("{}: key 'bench.delay.max_frames' = {} is below bench.delay.min_frames = {}", source, p.delay.max_frames,
         p.delay.min_frames);
  }
  for (const std::string* name : {&p.streams.cog, &p.streams.command}) {
    if (name->empty()) {
      fail("{}: the cog and command streams need names (bench.cog_stream, bench.command_stream)", source);
    }
  }
  return p;
}

std::string bench_params_toml(const BenchParams& params) {
  BenchParams copy = params;
  Writer writer;
  visit_bench(writer, copy);
  toml::table wrapped;
  wrapped.insert("bench", std::move(writer.root));
  std::ostringstream out;
  out << wrapped;
  return out.str();
}

std::string describe_bench_keys() {
  BenchParams defaults;
  KeyLister lister;
  visit_bench(lister, defaults);
  return lister.out;
}

std::string stream_name(const std::string& pattern, const std::string& prefix) {
  std::string out = pattern;
  const std::string token = "{prefix}";
  for (std::size_t at = out.find(token); at != std::string::npos; at = out.find(token, at + prefix.size())) {
    out.replace(at, token.size(), prefix);
  }
  return out;
}

}  // namespace aorl::lab
