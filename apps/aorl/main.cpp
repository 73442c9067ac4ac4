// aorl: self-optimizing adaptive-optics control with reinforcement learning — the command-line tool.

#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "aorl/core/error.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"aorl: closed-loop adaptive-optics simulation, classical and reinforcement-learning control"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "aorl 0.1.0");
  aorl::cli::add_simulate(app);
  aorl::cli::add_tune_integrator(app);
  aorl::cli::add_calibrate(app);
  aorl::cli::add_scenario(app);
  aorl::cli::add_bound(app);
  aorl::cli::add_compare(app);
  aorl::cli::add_report(app);
  aorl::cli::add_stream(app);
  aorl::cli::add_bench_emulator(app);
  aorl::cli::add_lab_sweep(app);
#ifdef AORL_RL_COMMANDS
  aorl::cli::add_train(app);
  aorl::cli::add_evaluate(app);
  aorl::cli::add_critic_check(app);
  aorl::cli::add_es_tune(app);
#endif
#ifdef AORL_HAVE_TORCH
  aorl::cli::add_export(app);
  aorl::cli::add_latency(app);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const aorl::Error& e) {
    std::fprintf(stderr, "aorl: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aorl: unexpected error: %s\n", e.what());
    return 3;
  }
  return 0;
}
