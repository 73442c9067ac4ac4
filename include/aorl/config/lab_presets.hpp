#pragma once
// The scenario presets of the paper's lab experiments (section 4): lab-vibrations, lab-powerlaw,
// lab-varying-vibration. They are registered with the other presets (config::preset_names) and run on the bench
// emulator or a real bench through `--bench PREFIX`, or in the simulator as the ideal version of the same bench.

#include <string>
#include <utility>
#include <vector>

namespace aorl::config {

/// (name, TOML text) of each lab preset.
const std::vector<std::pair<std::string, const char*>>& lab_presets();

}  // namespace aorl::config
