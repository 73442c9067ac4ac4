// The embedded scenario presets. Each reproduces one of the paper's experiments; docs/configuration.md explains the
// choices that the paper leaves open (vibration amplitudes, power-law RMS).

#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "aorl/config/lab_presets.hpp"
#include "aorl/config/scenario.hpp"
#include "aorl/core/error.hpp"

namespace aorl::config {
namespace {

// Amplitudes halve with frequency so that the integrator corrects the slowest line well, the middle one barely and
// amplifies the fastest (its rejection is > 1 above ~40 Hz at lag 3): useful but limited, as in the paper's figure 3.
constexpr const char* kVibrations = R"toml(name = "vibrations"
description = "Three vibrations per axis (paper section 3.1): x 13/37/91 Hz, y 11/43/87 Hz, 1 kHz, lag 3"

[loop]
rate_hz = 1000.0
lag_frames = 3
episode_length = 500

[[disturbance.vibration]]
axis = "x"
frequency_hz = 13.0
amplitude = 0.5

[[disturbance.vibration]]
axis = "x"
frequency_hz = 37.0
amplitude = 0.25

[[disturbance.vibration]]
axis = "x"
frequency_hz = 91.0
amplitude = 0.125

[[disturbance.vibration]]
axis = "y"
frequency_hz = 11.0
amplitude = 0.5

[[disturbance.vibration]]
axis = "y"
frequency_hz = 43.0
amplitude = 0.25

[[disturbance.vibration]]
axis = "y"
frequency_hz = 87.0
amplitude = 0.125
)toml";

constexpr const char* kPowerLaw = R"toml(name = "powerlaw"
description = """Temporal power law f^-8/3 above 2 Hz on both axes, 1 lambda/D RMS, new 500 ms realization per \
  episode (paper section 3.2)"""

[loop]
rate_hz = 1000.0
lag_frames = 3
episode_length = 500

[disturbance.power_law]
index = -2.6666666666666665
f_min_hz = 2.0
rms = 1.0
)toml";

// The paper's lab experiment of section 4.3 in simulation: an 18 Hz loop with 2 frames of lag (the lab had 2-3).
constexpr const char* kVaryingVibration = R"toml(name = "varying-vibration"
description = """One x vibration, amplitude U(0,1) lambda/D, frequency U(0,1.8) Hz, redrawn every 500 frames, 18 Hz \
  loop (paper section 4.3)"""

[loop]
rate_hz = 18.0
lag_frames = 2
episode_length = 500

[disturbance.varying_vibration]
axis = "x"
amplitude_min = 0.0
amplitude_max = 1.0
frequency_min_hz = 0.0
frequency_max_hz = 1.8
redraw_every = 500

[reward]
scale = 1.0
)toml";

// The high-order loop (docs/configuration.md, "High-order loop"): sized to train on two cores, as the loop of
// Landman et al. 2021 and PO4AO. 16 x 16 lenslets of 4 pupil pixels, 17 x 17 actuators on the lenslet corners.
constexpr const char* kHighOrder = R"toml(name = "highorder"
description = """High-order loop: D = 8 m, 16x16 Shack-Hartmann, 17x17 DM, r0 = 0.15 m, one 10 m/s layer, 1 kHz, lag 2, \
  H-band coronagraph"""

[loop]
rate_hz = 1000.0
lag_frames = 2
episode_length = 1000

[reward]
scale = 0.1

[telescope]
diameter_m = 8.0
pupil_samples = 64

[atmosphere]
r0_m = 0.15
outer_scale_m = 25.0

[[atmosphere.layer]]
cn2_weight = 1.0
velocity_mps = 10.0
direction_deg = 0.0

[dm]
actuators_across = 17

[wfs]
lenslets = 16
detector_pixels = 8
pixel_scale_lambda_d = 0.5
wavelength_m = 0.7e-6

[science]
wavelength_m = 1.6e-6
focal_q = 2
focal_num_airy = 10.0
coronagraph = true
every_frames = 1
)toml";

// The larger loop, PO4AO's bench size: 24 x 24 lenslets and 25 x 25 actuators.
constexpr const char* kHighOrderLarge = R"toml(name = "highorder-large"
description = """High-order loop: D = 8 m, 24x24 Shack-Hartmann, 25x25 DM, r0 = 0.15 m, one 10 m/s layer, 1 kHz, \
  lag 2, H-band coronagraph"""

[loop]
rate_hz = 1000.0
lag_frames = 2
episode_length = 1000

[reward]
scale = 0.1

[telescope]
diameter_m = 8.0
pupil_samples = 96

[atmosphere]
r0_m = 0.15
outer_scale_m = 25.0

[[atmosphere.layer]]
cn2_weight = 1.0
velocity_mps = 10.0
direction_deg = 0.0

[dm]
actuators_across = 25

[wfs]
lenslets = 24
detector_pixels = 8
pixel_scale_lambda_d = 0.5
wavelength_m = 0.7e-6

[science]
wavelength_m = 1.6e-6
focal_q = 2
focal_num_airy = 14.0
coronagraph = true
every_frames = 1
)toml";

const std::map<std::string, const char*>& presets() {
  static const std::map<std::string, const char*> table = [] {
    std::map<std::string, const char*> t{
        {"vibrations", kVibrations}, {"powerlaw", kPowerLaw}, {"varying-vibration", kVaryingVibration},
        {"highorder", kHighOrder}, {"highorder-large", kHighOrderLarge}};
    for (const auto& [name, text] : lab_presets()) t.emplace(name, text);  // the lab bench's ([bench]: src/lab)
    return t;
  }();
  return table;
}

}  // namespace

std::vector<std::string> preset_names() {
  std::vector<std::string> names;
  for (const auto& [name, text] : presets()) names.push_back(name);
  return names;
}

std::string preset_toml(const std::string& name) {
  const auto it = presets().find(name);
  if (it == presets().end()) {
    fail("unknown scenario '{}': not a file and not a preset (presets: {})", name, fmt::join(preset_names(), ", "));
  }
  return it->second;
}

}  // namespace aorl::config
