// aorl bench-emulator: the paper's SLM lab bench behind ImageStreamIO streams, as a separate process that a controller
// (aorl simulate/train/evaluate --bench PREFIX, or any milk/cacao client) closes the loop on.

#include <csignal>
#include <cstdio>

#include <fmt/format.h>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/lab/bench_config.hpp"
#include "aorl/lab/emulator.hpp"
#include "aorl/lab/stream.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"

namespace aorl::cli {
namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

}  // namespace

void add_bench_emulator(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario{"lab-vibrations", {}};
    std::string prefix = "lab_";
    double rate_hz = 0.0;
    bool lockstep = false;
    double lockstep_timeout_s = 1.0;
    std::uint64_t seed = 1;
    std::uint64_t frames = 0;
    double seconds = 0.0;
    std::uint64_t stall_after = 0;
    double stall_s = 0.0;
    bool keep_streams = false;
    bool keys = false;
    std::string report;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "bench-emulator",
      "Emulate the paper's SLM lab bench behind ImageStreamIO streams (COG out, corrector in), until Ctrl-C");
  options->scenario.add_to(*cmd);
  cmd->add_option("--prefix", options->prefix, "Stream name prefix (the {prefix} of the [bench] stream names)")
      ->capture_default_str();
  cmd->add_option("--rate-hz", options->rate_hz, "Frame rate, Hz; default: the scenario's loop.rate_hz");
  cmd->add_flag("--lockstep", options->lockstep,
                "Make each frame as soon as the controller answered the previous one (faster than real time, same "
                "frames as a controller that always answers in time)");
  cmd->add_option("--lockstep-timeout", options->lockstep_timeout_s,
                  "In lockstep, go on without a command after this, s")
      ->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the episodes the emulator starts by itself")
      ->check(kSeedCheck)->capture_default_str();
  cmd->add_option("--frames", options->frames, "Stop after this many frames (0 = run until stopped)");
  cmd->add_option("--seconds", options->seconds, "Stop after this long at the frame rate (real-time mode)");
  cmd->add_option("--stall-after", options->stall_after, "Fault injection: stall after this many frames");
  cmd->add_option("--stall-seconds", options->stall_s, "Fault injection: length of the stall, s");
  cmd->add_flag("--keep-streams", options->keep_streams, "Leave the stream files when stopping (default: remove)");
  cmd->add_flag("--keys", options->keys, "List the [bench] keys with their defaults and exit");
  cmd->add_option("--report", options->report, "Write a JSON report of the run to this file");

  cmd->callback([options] {
    if (options->keys) {
      std::printf("%s", lab::describe_bench_keys().c_str());
      return;
    }
    const config::Scenario scenario = options->scenario.load();
    const lab::BenchParams params = lab::parse_bench_params(scenario);
    lab::EmulatorOptions o;
    o.prefix = options->prefix;
    o.rate_hz = options->rate_hz;
    o.lockstep = options->lockstep;
    o.lockstep_timeout_s = options->lockstep_timeout_s;
    o.seed = options->seed;
    o.frames = options->frames;
    const double rate = options->rate_hz > 0.0 ? options->rate_hz : scenario.loop.rate_hz;
    if (options->seconds > 0.0) o.frames = static_cast<std::uint64_t>(std::llround(options->seconds * rate));
    o.stall_after = options->stall_after;
    o.stall_s = options->stall_s;
    o.keep_streams = options->keep_streams;
    o.stop = &g_stop;
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);

    std::fprintf(stderr, "bench-emulator: scenario %s, %s, streams %s and %s in %s\n", scenario.name.c_str(),
                 options->lockstep ? "lockstep" : fmt::format("{:g} Hz", rate).c_str(),
                 lab::stream_name(params.streams.cog, o.prefix).c_str(),
                 lab::stream_name(params.streams.command, o.prefix).c_str(), lab::Stream::directory().c_str());
    const lab::EmulatorReport r = lab::run_emulator(scenario, params, o);
    std::fprintf(stderr,
                 "bench-emulator: %llu frames, %llu episodes, %llu commands, %llu lockstep timeouts, %llu overruns, "
                 "%llu clipped frames\n",
                 static_cast<unsigned long long>(r.frames), static_cast<unsigned long long>(r.episodes),
                 static_cast<unsigned long long>(r.commands), static_cast<unsigned long long>(r.lockstep_timeouts),
                 static_cast<unsigned long long>(r.overruns), static_cast<unsigned long long>(r.clipped_frames));
    if (!options->report.empty()) {
      io::write_json(options->report, {{"frames", r.frames},
                                             {"episodes", r.episodes},
                                             {"commands", r.commands},
                                             {"lockstep_timeouts", r.lockstep_timeouts},
                                             {"overruns", r.overruns},
                                             {"clipped_frames", r.clipped_frames},
                                             {"scenario", scenario.name},
                                             {"prefix", o.prefix},
                                             {"rate_hz", rate},
                                             {"lockstep", o.lockstep}});
    }
  });
}

}  // namespace aorl::cli
