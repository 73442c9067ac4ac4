// Scenario loading, validation, overrides and the resolved dump. Every key is listed once, in visit_scenario(); the
// reader, the writer and the key documentation are visitors over that one list, so they cannot disagree.

#include "aorl/config/scenario.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "aorl/config/toml_reader.hpp"
#include "aorl/core/error.hpp"

namespace aorl::config {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Largest tilt amplitude, RMS or noise a scenario may give, lambda/D: far past any optics field (focal_num_airy) yet
// small enough that squares and sums of a long run stay finite.
constexpr double kMaxTilt = 1e3;

// Tables owned by other modules; kept verbatim in Scenario::extra_toml and validated where they are read.
const std::set<std::string> kModuleTables{"rdpg", "hindsight_ls", "bench", "lqg", "predictive", "integrator"};

std::string axis_name(int axis) { return axis == 0 ? "x" : "y"; }

// ---------------------------------------------------------------------------------------------------------------
// The one list of keys.

// The high-order loop's tables (visit_highorder, complete_highorder).
#include "highorder_keys.hpp"

template <typename V>
void visit_vibration(V& v, disturbance::VibrationParams& p) {
  v.axis("axis", p.axis, "Axis of the sinusoid: \"x\" or \"y\".");
  v.number("frequency_hz", p.frequency_hz, 0.0, kInf, "Frequency, Hz.");
  v.number("amplitude", p.amplitude, 0.0, kMaxTilt, "Peak amplitude, lambda/D.");
  v.optional_number("phase_rad", p.phase_rad, -kInf, kInf, "Phase, rad; absent = uniform random per episode.");
}

template <typename V>
void visit_power_law(V& v, disturbance::PowerLawParams& p) {
  v.number("index", p.index, -10.0, 0.0, "Power-law index of the temporal PSD (PSD ~ f^index).");
  v.number("f_min_hz", p.f_min_hz, 0.0, kInf, "Frequencies below this are removed, Hz.");
  v.number("rms", p.rms, 0.0, kMaxTilt, "RMS per axis of each realization, lambda/D.");
  v.axes("axes", p.axes, "Axes that receive an independent realization.");
}

template <typename V>
void visit_varying_vibration(V& v, disturbance::VaryingVibrationParams& p) {
  v.axis("axis", p.axis, "Axis of the sinusoid: \"x\" or \"y\".");
  v.number("amplitude_min", p.amplitude_min, 0.0, kMaxTilt, "Lowest amplitude drawn, lambda/D.");
  v.number("amplitude_max", p.amplitude_max, 0.0, kMaxTilt, "Highest amplitude drawn, lambda/D.");
  v.number("frequency_min_hz", p.frequency_min_hz, 0.0, kInf, "Lowest frequency drawn, Hz.");
  v.number("frequency_max_hz", p.frequency_max_hz, 0.0, kInf, "Highest frequency drawn, Hz.");
  v.integer("redraw_every", p.redraw_every, 1, std::numeric_limits<int>::max(),
            "Frames between redraws of amplitude, frequency and phase.");
}

template <typename V>
void visit_replay(V& v, disturbance::ReplayParams& p) {
  v.path("file", p.file, "Recorded tip/tilt: CSV with columns t_s,x,y (or x,y) or FITS; relative to the scenario.");
  v.number("scale", p.scale, -1e6, 1e6, "Multiplies the file's values to give lambda/D.");
  v.flag("remove_mean", p.remove_mean, "Subtract each axis' mean.");
  v.flag("random_start", p.random_start, "Start each episode at a random offset into the recording.");
}

template <typename V>
void visit_scenario(V& v, Scenario& s) {
  v.text("name", s.name, {}, "Scenario name.");
  v.text("description", s.description, {}, "One line describing the scenario.");
  v.table("loop", [&] {
    v.number("rate_hz", s.loop.rate_hz, 1e-3, 1e7, "Loop rate, Hz.");
    v.integer("lag_frames", s.loop.lag_frames, 1, 1000, "Servo lag tau: DM_t = DM_{t-1} + a_{t-tau}, frames.");
    v.integer("lag_jitter_frames", s.loop.lag_jitter_frames, 0, 1000,
              "Extra lag drawn per command, uniform in [0, this]: a bench's varying delay; 0 = fixed lag, frames.");
    v.number("lag_jitter_dwell_frames", s.loop.lag_jitter_dwell_frames, 1.0, 1e9,
             "Mean number of commands a drawn lag holds before the next draw (1 = every command draws), frames.");
    v.integer("episode_length", s.loop.episode_length, 1, 100000000,
              "Frames per episode; disturbance and corrector reset at each start.");
    v.number("action_limit_rad", s.loop.action_limit_rad, 0.0, kInf,
             "Incremental command components are clipped to +-this, rad RMS.");
    v.number("stroke_limit_rad", s.loop.stroke_limit_rad, 0.0, kInf,
             "Corrector position clipped to +-this, rad RMS; 0 = unlimited.");
  });
  v.table("optics", [&] {
    v.number("diameter_m", s.optics.diameter_m, 1e-6, kInf, "Aperture diameter D, m.");
    v.number("wavelength_m", s.optics.wavelength_m, 1e-9, 1e-3, "Wavelength, m.");
    v.integer("pupil_samples", s.optics.pupil_samples, 16, 1024,
              "N, pupil pixels across the aperture (fewer than 16 sample a tilt too coarsely to mean anything).");
    v.integer("focal_q", s.optics.focal_q, 1, 64, "q, focal pixels per lambda/D.");
    v.number("focal_num_airy", s.optics.focal_num_airy, 0.5, 1000.0, "Focal field half-width, lambda/D.");
  });
  v.table("disturbance", [&] {
    v.table_array("vibration", s.disturbance.vibration,
                  [&](disturbance::VibrationParams& p) { visit_vibration(v, p); });
    v.optional_table("power_law", s.disturbance.power_law,
                     [&](disturbance::PowerLawParams& p) { visit_power_law(v, p); });
    v.optional_table("varying_vibration", s.disturbance.varying_vibration,
                     [&](disturbance::VaryingVibrationParams& p) { visit_varying_vibration(v, p); });
    v.optional_table("replay", s.disturbance.replay, [&](disturbance::ReplayParams& p) { visit_replay(v, p); });
  });
  v.table("sensor", [&] {
    v.text("model", s.sensor.model, {"optics", "linear"},
           "\"optics\": focal image + centre of gravity; \"linear\": observation = residual tilt.");
    v.number("noise_rms", s.sensor.noise_rms, 0.0, kMaxTilt, "Gaussian noise per observation component, lambda/D.");
  });
  v.table("reward", [&] { v.number("scale", s.reward.scale, 1e-12, kInf, "b in r = -(x^2 + y^2)/b^2, lambda/D."); });
  visit_highorder(v, s);
}

// ---------------------------------------------------------------------------------------------------------------
// Reader: TOML -> Scenario, with type, range and unknown-key checks.

class Reader : public TomlReader {
 public:
  Reader(const toml::table& root, std::string source, std::filesystem::path base_dir)
      : TomlReader(&root, std::move(source), "", "aorl scenario keys"), base_dir_(std::move(base_dir)) {}

  using TomlReader::text;

  void axis(const char* key, int& value, const char*) {
    std::string name = axis_name(value);
    text(key, name, {"x", "y"}, "");
    value = name == "x" ? 0 : 1;
  }

  void axes(const char* key, std::vector<int>& value, const char*) {
    const toml::node* node = find(key);
    if (!node) return;
    const toml::array* array = node->as_array();
    if (!array) fail_key(key, node, "an array of \"x\"/\"y\"");
    value.clear();
    for (const toml::node& item : *array) {
      auto s = item.value_exact<std::string>();
      if (!s || (*s != "x" && *s != "y")) fail("{}: key '{}' must hold only \"x\" and \"y\"", source(), path(key));
      value.push_back(*s == "x" ? 0 : 1);
    }
  }

  void path(const char* key, std::filesystem::path& value, const char*) {
    std::string text_value;
    const toml::node* node = find(key);
    if (!node) {
      if (value.empty()) fail("{}: key '{}' is required", source(), path(key));
      return;
    }
    text(key, text_value, {}, "");
    std::filesystem::path p(text_value);
    value = p.is_absolute() ? p : base_dir_ / p;
  }

  /// Checks that every key of the root table was read (module tables excepted).
  void finish_root() { finish(kModuleTables); }

 private:
  using TomlReader::path;
  std::filesystem::path base_dir_;
};

// ---------------------------------------------------------------------------------------------------------------
// Writer: Scenario -> TOML (every key, defaults included).

class Writer {
 public:
  toml::table root;

  Writer() { stack_.push_back(&root); }

  void number(const char* key, double& value, double, double, const char*) { top().insert_or_assign(key, value); }
  void optional_number(const char* key, std::optional<double>& value, double, double, const char*) {
    if (value) top().insert_or_assign(key, *value);
  }
  void integer(const char* key, int& value, int, int, const char*) {
    top().insert_or_assign(key, static_cast<std::int64_t>(value));
  }
  void text(const char* key, std::string& value, std::initializer_list<const char*>, const char*) {
    top().insert_or_assign(key, value);
  }
  void flag(const char* key, bool& value, const char*) { top().insert_or_assign(key, value); }
  void axis(const char* key, int& value, const char*) { top().insert_or_assign(key, axis_name(value)); }
  void axes(const char* key, std::vector<int>& value, const char*) {
    toml::array array;
    for (int a : value) array.push_back(axis_name(a));
    top().insert_or_assign(key, std::move(array));
  }
  void path(const char* key, std::filesystem::path& value, const char*) {
    top().insert_or_assign(key, std::filesystem::absolute(value).lexically_normal().string());
  }

  template <typename F>
  void table(const char* key, F&& body) {
    toml::table sub;
    stack_.push_back(&sub);
    body();
    stack_.pop_back();
    top().insert_or_assign(key, std::move(sub));
  }
  template <typename T, typename F>
  void optional_table(const char* key, std::optional<T>& value, F&& body) {
    if (value) table(key, [&] { body(*value); });
  }
  template <typename T, typename F>
  void table_array(const char* key, std::vector<T>& value, F&& body) {
    if (value.empty()) return;
    toml::array array;
    for (T& item : value) {
      toml::table sub;
      stack_.push_back(&sub);
      body(item);
      stack_.pop_back();
      array.push_back(std::move(sub));
    }
    top().insert_or_assign(key, std::move(array));
  }

 private:
  toml::table& top() { return *stack_.back(); }
  std::vector<toml::table*> stack_;
};

// ---------------------------------------------------------------------------------------------------------------
// Key lister: one documentation line per key with its default.

class KeyLister {
 public:
  std::string out;

  void number(const char* key, double& value, double lo, double hi, const char* doc) {
    line(key, fmt::format("{}", value), fmt::format("{} [{}, {}]", doc, lo, hi));
  }
  void optional_number(const char* key, std::optional<double>&, double, double, const char* doc) {
    line(key, "(absent)", doc);
  }
  void integer(const char* key, int& value, int lo, int hi, const char* doc) {
    line(key, fmt::format("{}", value), fmt::format("{} [{}, {}]", doc, lo, hi));
  }
  void text(const char* key, std::string& value, std::initializer_list<const char*>, const char* doc) {
    line(key, fmt::format("\"{}\"", value), doc);
  }
  void flag(const char* key, bool& value, const char* doc) { line(key, value ? "true" : "false", doc); }
  void axis(const char* key, int& value, const char* doc) { line(key, fmt::format("\"{}\"", axis_name(value)), doc); }
  void axes(const char* key, std::vector<int>&, const char* doc) { line(key, "[\"x\", \"y\"]", doc); }
  void path(const char* key, std::filesystem::path&, const char* doc) { line(key, "(required)", doc); }

  template <typename F>
  void table(const char* key, F&& body) {
    prefix_.push_back(key);
    body();
    prefix_.pop_back();
  }
  template <typename T, typename F>
  void optional_table(const char* key, std::optional<T>&, F&& body) {
    T defaults;
    prefix_.push_back(std::string(key) + " (optional table)");
    body(defaults);
    prefix_.pop_back();
  }
  template <typename T, typename F>
  void table_array(const char* key, std::vector<T>&, F&& body) {
    T defaults;
    prefix_.push_back(std::string(key) + "[i] (array of tables)");
    body(defaults);
    prefix_.pop_back();
  }

 private:
  void line(const char* key, const std::string& value, const std::string& doc) {
    std::string full;
    for (const auto& p : prefix_) full += p + ".";
    full += key;
    out += fmt::format("{} = {}\n    {}\n", full, value, doc);
  }
  std::vector<std::string> prefix_;
};

// ---------------------------------------------------------------------------------------------------------------
// Overrides.

void apply_override(toml::table& root, const std::string& assignment, const std::string& source) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    fail("--set '{}': expected key=value, e.g. loop.lag_frames=2", assignment);
  }
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);

  const toml::table parsed = parse_override_value(text);

  // Walk the dotted path, creating tables as needed; numeric segments index arrays of tables.
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string part; std::getline(ss, part, '.');) parts.push_back(part);
  toml::node* current = &root;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    const std::string& part = parts[i];
    if (toml::table* table = current->as_table()) {
      if (!table->contains(part)) table->insert(part, toml::table{});
      current = table->get(part);
    } else if (toml::array* array = current->as_array()) {
      std::size_t index = 0;
      try {
        index = std::stoul(part);
      } catch (const std::exception&) {
        fail("{}: --set '{}': '{}' indexes an array and must be a number", source, assignment, part);
      }
      if (index > array->size()) {
        fail("{}: --set '{}': index {} is beyond the {} elements of the array", source, assignment, index,
             array->size());
      }
      if (index == array->size()) array->push_back(toml::table{});
      current = array->get(index);
    } else {
      fail("{}: --set '{}': '{}' is not a table", source, assignment, part);
    }
  }
  toml::table* target = current->as_table();
  if (!target) fail("{}: --set '{}': the parent of '{}' is not a table", source, assignment, parts.back());
  parsed.get("v")->visit([&](const auto& value) { target->insert_or_assign(parts.back(), value); });
}

void check_consistency(const Scenario& s, const std::string& source) {
  const double pixels = 2.0 * s.optics.focal_q * s.optics.focal_num_airy;
  if (std::abs(pixels - std::round(pixels)) > 1e-9) {
    fail("{}: optics.focal_q * optics.focal_num_airy * 2 = {} must be an integer number of focal pixels", source,
         pixels);
  }
  if (const auto& v = s.disturbance.varying_vibration) {
    if (v->amplitude_max < v->amplitude_min) {
      fail("{}: disturbance.varying_vibration.amplitude_max = {} is below amplitude_min = {}", source,
           v->amplitude_max, v->amplitude_min);
    }
    if (v->frequency_max_hz < v->frequency_min_hz) {
      fail("{}: disturbance.varying_vibration.frequency_max_hz = {} is below frequency_min_hz = {}", source,
           v->frequency_max_hz, v->frequency_min_hz);
    }
  }
  for (std::size_t i = 0; i < s.disturbance.vibration.size(); ++i) {
    if (s.disturbance.vibration[i].frequency_hz > s.loop.rate_hz / 2) {
      fail("{}: disturbance.vibration.{}.frequency_hz = {} is above the Nyquist frequency {} Hz of loop.rate_hz",
           source, i, s.disturbance.vibration[i].frequency_hz, s.loop.rate_hz / 2);
    }
  }
}

}  // namespace

Scenario parse_scenario(const std::string& toml_text, const std::string& source,
                        const std::filesystem::path& base_dir, const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    fail("{}:{}:{}: TOML syntax error: {}", source, e.source().begin.line, e.source().begin.column,
         e.description());
  }
  for (const auto& assignment : overrides) apply_override(root, assignment, source);

  Scenario scenario;
  scenario.name = std::filesystem::path(source).stem().string();
  try {
    Reader reader(root, source, base_dir);
    visit_scenario(reader, scenario);
    reader.finish_root();
    check_consistency(scenario, source);
    complete_highorder(scenario, source);
  } catch (const Error& e) {
    // A bad value given on the command line: say so, since the file or preset named first is not where it is.
    const std::string message = e.what();
    for (const auto& assignment : overrides) {
      const std::string key = assignment.substr(0, assignment.find('='));
      if (message.find("'" + key + "'") != std::string::npos) fail("{} (given by --set {})", message, assignment);
    }
    throw;
  }

  toml::table extra;
  for (const auto& name : kModuleTables) {
    if (const toml::node* node = root.get(name)) {
      node->visit([&](const auto& value) { extra.insert(name, value); });
    }
  }
  std::ostringstream out;
  out << extra;
  scenario.extra_toml = out.str();
  return scenario;
}

Scenario load_scenario(const std::string& preset_or_file, const std::vector<std::string>& overrides) {
  const std::filesystem::path file(preset_or_file);
  if (std::filesystem::is_regular_file(file)) {
    std::ifstream in(file);
    if (!in) fail("{}: cannot read the scenario file", file.string());
    std::stringstream text;
    text << in.rdbuf();
    return parse_scenario(text.str(), file.string(), std::filesystem::absolute(file).parent_path(), overrides);
  }
  if (file.extension() == ".toml") fail("{}: scenario file not found", file.string());
  Scenario s = parse_scenario(preset_toml(preset_or_file), "preset " + preset_or_file,
                              std::filesystem::current_path(), overrides);
  return s;
}

std::string to_toml(const Scenario& scenario) {
  Scenario copy = scenario;
  Writer writer;
  visit_scenario(writer, copy);
  std::ostringstream out;
  out << writer.root;
  if (!scenario.extra_toml.empty()) out << "\n\n" << scenario.extra_toml << "\n";
  return out.str();
}

std::string describe_keys() {
  Scenario defaults;
  KeyLister lister;
  visit_scenario(lister, defaults);
  return lister.out;
}

}  // namespace aorl::config
