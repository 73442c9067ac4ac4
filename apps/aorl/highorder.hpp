#pragma once
// `aorl simulate` and `aorl compare` on a high-order scenario (one with a [telescope] table): the modal baselines of
// control::ModalBaselines, measured by analysis::run_highorder (docs/highorder.md, "Runs").

#include <CLI/CLI.hpp>
#include <cstdint>
#include <filesystem>
#include <string>

#include "aorl/config/scenario.hpp"
#include "aorl/control/modal_baselines.hpp"

namespace aorl::cli {

/// The baselines' options with what `cmd` was given of --gain, --leak, --history, --regularization and --id-seconds
/// (the fit's length), the fit on `id_seed`. Throws aorl::Error naming an option that `cmd` was given but the
/// high-order loop does not take (--bench, --policy, --averages, --startup, --tune-seconds, --turbulence-order).
control::ModalBaselineOptions highorder_options(const CLI::App& cmd, const config::Scenario& scenario,
                                                std::uint64_t id_seed);

/// aorl simulate: `controller` (one of control::kModalBaselineNames) for `seconds` on `seed`; writes summary.json and
/// analysis::write_highorder_run's files into `dir` (prepared by the caller).
void simulate_highorder(const config::Scenario& scenario, const std::string& controller,
                        const control::ModalBaselineOptions& options, double seconds, std::uint64_t seed,
                        const std::filesystem::path& dir);

/// aorl compare: every baseline on the same realization (`seed`), statistics after `settle_seconds` (negative: the
/// default of analysis::highorder_settle_frames); prints the table and writes table.md, summary.json, contrast.csv
/// (one column per controller) and one sub-folder per controller with its run's files.
void compare_highorder(const config::Scenario& scenario, const control::ModalBaselineOptions& options, double seconds,
                       double settle_seconds, std::uint64_t seed, const std::filesystem::path& dir);

}  // namespace aorl::cli
