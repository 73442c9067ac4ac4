#pragma once
// Each subcommand lives in its own file and registers itself on the top-level app.

#include <CLI/CLI.hpp>

namespace aorl::cli {

void add_simulate(CLI::App& app);
void add_tune_integrator(CLI::App& app);
void add_calibrate(CLI::App& app);
void add_scenario(CLI::App& app);
void add_bound(CLI::App& app);
void add_compare(CLI::App& app);
void add_report(CLI::App& app);
void add_stream(CLI::App& app);
void add_bench_emulator(CLI::App& app);
void add_lab_sweep(CLI::App& app);
#ifdef AORL_RL_COMMANDS
void add_train(CLI::App& app);
void add_evaluate(CLI::App& app);
void add_critic_check(CLI::App& app);
void add_es_tune(CLI::App& app);
#endif
#ifdef AORL_HAVE_TORCH
void add_export(CLI::App& app);
void add_latency(CLI::App& app);
#endif

}  // namespace aorl::cli
