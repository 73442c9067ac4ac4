// The lab presets. The bench itself is the [bench] defaults (the paper's: 8-bit SLM using gray levels 25-225, a
// +-0.1 lambda/D dynamic range, a delay of 2 or 3 frames at 18 Hz); the loop keys below are what the paper states:
// 18 Hz, episodes of 500 frames, reward scale b = 0.05 lambda/D. What the paper leaves open (the lab's vibration
// frequencies and amplitudes, the power law's RMS, the camera noise) is chosen here and explained in docs/lab.md.
//
// Common choices: a linear sensor (the bench's camera gives the centre of gravity directly; at +-0.1 lambda/D the
// optics model's COG is linear anyway), loop.lag_frames = 2 (the nominal delay, used by the simulator and for the
// bench's pseudo-open-loop estimate), commands up to 0.16 rad RMS (0.1 lambda/D, the whole range) per frame and a
// corrector stroke of 0.32 rad RMS (0.2 lambda/D: enough to cancel a full-range disturbance), camera noise 0.002
// lambda/D RMS per axis. The common [rdpg] table (kLabRdpg) converts the paper's exploration (sigma0 = 0.3 in SLM
// units, section 4: "the same hyperparameters") into rad RMS and scales the networks' inputs; everything else is the
// simulation's.

#include "aorl/config/lab_presets.hpp"

#include <string>

namespace aorl::config {
namespace {

// The frequencies sit where the simulation's sit relative to the integrator's bandwidth: at 1 kHz with a lag of 3 an
// integrator's rejection crosses 0 dB near 35-45 Hz, at 18 Hz with a delay of 2-3 frames near 1.1-1.3 Hz, so
// 13/37/91 Hz become about 0.4/1.1/2.5 Hz (x) and 11/43/87 Hz about 0.35/1.3/2.4 Hz (y). The amplitudes halve with
// frequency as in the simulation preset and add up to 0.07 lambda/D, inside the SLM's range.
constexpr const char* kLabVibrations = R"toml(name = "lab-vibrations"
description = """Lab bench (paper section 4.2): three vibrations per axis shown by the SLM, x 0.4/1.1/2.5 Hz, y \
  0.35/1.3/2.4 Hz, 18 Hz, delay 2-3 frames, b = 0.05 lambda/D"""

[loop]
rate_hz = 18.0
lag_frames = 2
episode_length = 500
action_limit_rad = 0.16
stroke_limit_rad = 0.32

[sensor]
model = "linear"
noise_rms = 0.002

[reward]
scale = 0.05

[[disturbance.vibration]]
axis = "x"
frequency_hz = 0.4
amplitude = 0.04

[[disturbance.vibration]]
axis = "x"
frequency_hz = 1.1
amplitude = 0.02

[[disturbance.vibration]]
axis = "x"
frequency_hz = 2.5
amplitude = 0.01

[[disturbance.vibration]]
axis = "y"
frequency_hz = 0.35
amplitude = 0.04

[[disturbance.vibration]]
axis = "y"
frequency_hz = 1.3
amplitude = 0.02

[[disturbance.vibration]]
axis = "y"
frequency_hz = 2.4
amplitude = 0.01
)toml";

// A new f^-8/3 realization per 500-frame episode (27.8 s at 18 Hz); only the mean is removed (f_min = one cycle per
// episode, as 2 Hz is for the simulation's 500 ms episodes). 0.025 lambda/D RMS per axis keeps three sigma inside the
// SLM's range.
constexpr const char* kLabPowerLaw = R"toml(name = "lab-powerlaw"
description = """Lab bench (paper section 4.4): temporal power law f^-8/3 on both axes, 0.025 lambda/D RMS, new \
  realization per 500-frame episode, 18 Hz, delay 2-3 frames, b = 0.05 lambda/D"""

[loop]
rate_hz = 18.0
lag_frames = 2
episode_length = 500
action_limit_rad = 0.16
stroke_limit_rad = 0.32

[sensor]
model = "linear"
noise_rms = 0.002

[reward]
scale = 0.05

[disturbance.power_law]
index = -2.6666666666666665
f_min_hz = 0.036
rms = 0.025
)toml";

// The paper's amplitude "between 0 and 1" is in SLM units, 1 being the full range (0.1 lambda/D).
constexpr const char* kLabVaryingVibration = R"toml(name = "lab-varying-vibration"
description = """Lab bench (paper section 4.3): one x vibration, amplitude U(0, 0.1) lambda/D (0-1 SLM units), \
  frequency U(0, 1.8) Hz, redrawn every 500 frames, 18 Hz, delay 2-3 frames, b = 0.05 lambda/D"""

[loop]
rate_hz = 18.0
lag_frames = 2
episode_length = 500
action_limit_rad = 0.16
stroke_limit_rad = 0.32

[sensor]
model = "linear"
noise_rms = 0.002

[reward]
scale = 0.05

[disturbance.varying_vibration]
axis = "x"
amplitude_min = 0.0
amplitude_max = 0.1
frequency_min_hz = 0.0
frequency_max_hz = 1.8
redraw_every = 500
)toml";

// The [rdpg] table of every lab preset. The paper's exploration sigma0 = 0.3 is in its action units, 1 = the SLM's
// full range (0.1 lambda/D = 0.157 rad RMS); the networks read observations in units of b (0.05 lambda/D) and actions
// in units of the SLM's range (0.16 rad), so that their inputs are of order one as in the simulation.
constexpr const char* kLabRdpg = R"toml(
[rdpg]
sigma0_rad = 0.047
observation_scale = 0.05
action_scale = 0.16
)toml";

}  // namespace

const std::vector<std::pair<std::string, const char*>>& lab_presets() {
  // Each preset's own tables, then the common [rdpg] table (kept alive here for the returned pointers).
  static const std::vector<std::string> texts{std::string(kLabVibrations) + kLabRdpg,
                                               std::string(kLabPowerLaw) + kLabRdpg,
                                               std::string(kLabVaryingVibration) + kLabRdpg};
  static const std::vector<std::pair<std::string, const char*>> presets{
      {"lab-vibrations", texts[0].c_str()},
      {"lab-powerlaw", texts[1].c_str()},
      {"lab-varying-vibration", texts[2].c_str()}};
  return presets;
}

}  // namespace aorl::config
