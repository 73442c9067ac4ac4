#pragma once
// The bench emulator: BenchPhysics behind ImageStreamIO streams, so that aorl (or any milk/cacao client) can close the
// loop on it exactly as on the lab bench. It creates the streams
//   <cog>    2x1 float32   measured centre of gravity (x, y), in COG units (lambda/D / bench.cog_lambda_d_per_unit)
//   <cmd>    2x1 float32   corrector position (x, y) in command units (SLM units by default), read every frame
//   <truth>  12 float64    per frame: episode frame, episode id, d_x, d_y, C_x, C_y, s_x, s_y (lambda/D), delay of
//                          the command queued this frame, SLM clipped (0/1), emulator frame, the COG cnt0 it goes with
//   <reset>  2 uint64      written by the environment: [request id, seed] starts a new episode at the next frame
//   <img>    NxN float32   PSF core image, if bench.camera.image
// and then, frame by frame: read the newest command (and any episode request), advance the physics, write truth,
// image and, last, the COG (whose semaphores wake the controller).
//
// Timing: at the scenario's rate (18 Hz in the lab presets) on a monotonic clock, faster or slower with
// EmulatorOptions::rate_hz, or in lockstep: each frame waits (up to lockstep_timeout_s) for the controller's next
// command, which gives the same frames as real time with a controller that always answers in time, only faster.
// Without episode requests the emulator starts a new episode every loop.episode_length frames by itself, as the
// paper's bench did; requests from the environment take over from the first one on.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "aorl/config/scenario.hpp"
#include "aorl/lab/bench_config.hpp"

namespace aorl::lab {

/// How to run the emulator.
struct EmulatorOptions {
  std::string prefix;              ///< Replaces {prefix} in the stream names of [bench].
  double rate_hz = 0.0;            ///< Frame rate; 0 = the scenario's loop.rate_hz.
  bool lockstep = false;           ///< Wait for a command before each frame instead of keeping time.
  double lockstep_timeout_s = 1.0; ///< In lockstep, go on without a command after this, s.
  std::uint64_t seed = 1;          ///< Seed of the episodes the emulator starts by itself (seed, seed + 1, ...).
  std::uint64_t frames = 0;        ///< Stop after this many frames; 0 = run until stopped.
  std::uint64_t stall_after = 0;   ///< Fault injection: after this many frames, publish nothing for stall_s; 0 = never.
  double stall_s = 0.0;            ///< Length of the injected stall, s.
  bool keep_streams = false;       ///< Leave the stream files in place on exit (default: remove them).
  const std::atomic<bool>* stop = nullptr;  ///< Set to true (e.g. by a signal handler) to stop after the frame.
  /// Called after every published frame with the emulator frame count (e.g. for progress); may be empty.
  std::function<void(std::uint64_t)> on_frame;
};

/// What a run did.
struct EmulatorReport {
  std::uint64_t frames = 0;          ///< Frames published.
  std::uint64_t episodes = 0;        ///< Episodes started (by itself or on request).
  std::uint64_t commands = 0;        ///< New commands received.
  std::uint64_t lockstep_timeouts = 0;  ///< Frames made without a new command in lockstep mode.
  std::uint64_t overruns = 0;        ///< Frames started late by more than one period (real-time mode).
  std::uint64_t clipped_frames = 0;  ///< Frames where the SLM ramp hit the gray-level window.
};

/// Creates the streams and runs the bench until options.frames, options.stop or a fatal stream error (aorl::Error).
EmulatorReport run_emulator(const config::Scenario& scenario, const BenchParams& params,
                            const EmulatorOptions& options);

/// Number of values in the truth stream, and the index of each.
inline constexpr int kTruthValues = 12;
enum TruthIndex : int {
  kTruthFrame = 0, kTruthEpisode, kTruthDistX, kTruthDistY, kTruthCorrX, kTruthCorrY, kTruthResX, kTruthResY,
  kTruthDelay, kTruthClipped, kTruthEmulatorFrame, kTruthCogCnt0
};

}  // namespace aorl::lab
