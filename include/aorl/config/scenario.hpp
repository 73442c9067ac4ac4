#pragma once
// A scenario: everything that defines a closed-loop experiment (loop timing, optics, disturbances, sensor, reward).
// It is a preset name or a TOML file; every key has a documented default (see docs/configuration.md or
// `aorl scenario keys`), an unknown key, a wrong type or an out-of-range value is an aorl::Error naming the key, and
// the fully resolved scenario is written beside every result (`scenario.toml`).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "aorl/config/highorder.hpp"
#include "aorl/disturbance/sources.hpp"
#include "aorl/optics/tiptilt_imager.hpp"

namespace aorl::config {

/// Loop timing and the corrector.
struct LoopParams {
  double rate_hz = 1000.0;          ///< Loop rate, Hz.
  int lag_frames = 3;               ///< Servo lag tau: DM_t = DM_{t-1} + a_{t-tau}, frames.
  int lag_jitter_frames = 0;        ///< Each command's lag is tau + U{0..this}, drawn per command; 0 = fixed lag.
  double lag_jitter_dwell_frames = 1.0;  ///< Mean commands a drawn lag holds (1 = a new draw for every command).
  int episode_length = 500;         ///< Frames per episode; the disturbance and the corrector reset at each start.
  double action_limit_rad = 1.0;    ///< Each incremental command component is clipped to +-this, rad RMS.
  double stroke_limit_rad = 0.0;    ///< The corrector position is clipped to +-this, rad RMS; 0 = unlimited.
};

/// How the observation is made from the residual tilt.
struct SensorParams {
  std::string model = "optics";     ///< "optics" (focal image + centre of gravity) or "linear" (o = residual).
  double noise_rms = 0.0;           ///< Gaussian noise added to each observation component, lambda/D.
};

/// The reward r_t = -(x_t^2 + y_t^2) / b^2 of the observed centre of gravity.
struct RewardParams {
  double scale = 4.0;               ///< b, lambda/D.
};

/// The sum of disturbance sources; absent sources contribute nothing.
struct DisturbanceParams {
  std::vector<disturbance::VibrationParams> vibration;
  std::optional<disturbance::PowerLawParams> power_law;
  std::optional<disturbance::VaryingVibrationParams> varying_vibration;
  std::optional<disturbance::ReplayParams> replay;
};

/// A fully resolved scenario.
struct Scenario {
  std::string name;                 ///< Preset name or file stem.
  std::string description;          ///< One line for reports.
  LoopParams loop;
  optics::OpticsParams optics;
  DisturbanceParams disturbance;
  SensorParams sensor;
  RewardParams reward;
  /// The high-order loop (config/highorder.hpp): present together, when the scenario has a [telescope] table.
  std::optional<optics::TelescopeParams> telescope;
  std::optional<AtmosphereParams> atmosphere;
  std::optional<DmParams> dm;
  std::optional<WfsParams> wfs;
  std::optional<ScienceCameraParams> science;
  /// Tables that belong to other modules (e.g. [rdpg]); validated by the module that reads them.
  std::string extra_toml;
};

/// Names of the embedded presets (vibrations, powerlaw, varying-vibration, ...).
std::vector<std::string> preset_names();

/// The TOML text of an embedded preset; throws aorl::Error listing the presets if `name` is not one.
std::string preset_toml(const std::string& name);

/// Loads a scenario from a preset name or a TOML file path, then applies `overrides` ("dotted.key=value", the value
/// parsed as TOML, else taken as a string; array elements by index, e.g. "disturbance.vibration.0.amplitude=0.3").
Scenario load_scenario(const std::string& preset_or_file, const std::vector<std::string>& overrides = {});

/// Parses a scenario from TOML text; `source` names it in error messages, `base_dir` resolves relative paths.
Scenario parse_scenario(const std::string& toml_text, const std::string& source,
                        const std::filesystem::path& base_dir, const std::vector<std::string>& overrides = {});

/// The fully resolved scenario as TOML (every key, defaults included), loadable by load_scenario.
std::string to_toml(const Scenario& scenario);

/// One line per key: "dotted.key = default  # doc", for `aorl scenario keys` and the docs.
std::string describe_keys();

}  // namespace aorl::config
