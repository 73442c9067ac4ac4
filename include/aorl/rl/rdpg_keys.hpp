#pragma once
// The keys of rl::RdpgConfig (rdpg.hpp) as data: one table in src/rl/rdpg_config.cpp from which `--rdpg key=value`, a
// scenario's [rdpg] table, DIR/rdpg.toml, the range checks and docs/rl.md's key list come. Torch-free.

#include <string>
#include <vector>

namespace aorl::rl {

/// One key of RdpgConfig: its name, unit, range and doc line.
struct RdpgKey {
  const char* name;
  const char* unit;   ///< "" = none
  std::string range;  ///< e.g. ">= 1", "in (0, 1]", ">= 0 (0 = off)"; "" = any value of its type
  const char* doc;
};

/// Every key of RdpgConfig, in the order of RdpgConfig::to_toml().
const std::vector<RdpgKey>& rdpg_keys();

/// "rdpg.key = default  # doc [unit; range; stabilised: value]" per key, the defaults the paper's: the key list of
/// docs/rl.md.
std::string describe_rdpg_keys();

}  // namespace aorl::rl
