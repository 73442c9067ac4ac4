#include "aorl/lab/emulator.hpp"

#include <time.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"
#include "aorl/lab/bench_physics.hpp"
#include "aorl/lab/stream.hpp"
#include "aorl/optics/tiptilt_imager.hpp"

namespace aorl::lab {
namespace {

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t t) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t % 1000000000LL);
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);  // an interrupting signal ends the sleep early
}

bool stopped(const EmulatorOptions& o) { return o.stop && o.stop->load(); }

constexpr std::chrono::nanoseconds kWaitSlice = std::chrono::milliseconds(50);

// Removes the streams it made when the emulator ends, however it ends.
struct StreamCleanup {
  std::vector<std::string> names;
  bool keep = false;
  ~StreamCleanup() {
    if (keep) return;
    for (const auto& n : names) Stream::remove(n);
  }
};

}  // namespace

EmulatorReport run_emulator(const config::Scenario& scenario, const BenchParams& params,
                            const EmulatorOptions& options) {
  const double rate_hz = options.rate_hz > 0.0 ? options.rate_hz : scenario.loop.rate_hz;
  if (!(rate_hz > 0.0)) fail("bench emulator: the frame rate must be positive, got {} Hz", rate_hz);
  const auto name = [&](const std::string& pattern) { return stream_name(pattern, options.prefix); };

  // The streams of the bench.
  StreamCleanup cleanup;
  cleanup.keep = options.keep_streams;
  auto make = [&](const std::string& stream, std::vector<std::uint32_t> shape, DataType type, int keywords = 0) {
    Stream s = Stream::create({stream, std::move(shape), type, kDefaultSemaphores, keywords});
    s.set_owner(static_cast<std::int32_t>(::getpid()));
    cleanup.names.push_back(stream);
    return s;
  };
  // The optional streams first and the COG last: a client that sees the COG finds the others already there.
  std::optional<Stream> truth, reset, image;
  if (!params.streams.truth.empty()) truth = make(name(params.streams.truth), {kTruthValues}, DataType::f64);
  if (!params.streams.reset.empty()) reset = make(name(params.streams.reset), {2}, DataType::u64);
  const auto pixels = static_cast<std::uint32_t>(params.camera.image_pixels);
  if (params.camera.image && !params.streams.image.empty()) {
    image = make(name(params.streams.image), {pixels, pixels}, DataType::f32);
  }
  Stream command = make(name(params.streams.command), {2, 1}, DataType::f32, 1);
  command.set_keyword(0, {"LDPERUNI", 'D', 0, params.command_scale(), "", "PSF shift per command unit, lambda/D"});
  // The COG stream's keywords say what the emulator runs (a client records them: lab::open_bench_for_run), whatever
  // the client's own [bench] table says about the delay and the SLM.
  const std::vector<StreamKeyword> cog_keywords{
      {"UNITS", 'S', 0, 0.0, params.cog_lambda_d_per_unit == 1.0 ? "lambda/D" : "scaled",
       "COG units; lambda/D per unit in LDPERUNI"},
      {"LDPERUNI", 'D', 0, params.cog_lambda_d_per_unit, "", "lambda/D per COG unit"},
      {"RATE_HZ", 'D', 0, rate_hz, "", "frame rate of the emulated bench, Hz"},
      {"SCENARIO", 'S', 0, 0.0, scenario.name.substr(0, 15), "scenario of the emulated disturbance"},
      {"DLYMIN", 'L', params.delay.min_frames, 0.0, "", "shortest delay, frames"},
      {"DLYMAX", 'L', params.delay.max_frames, 0.0, "", "longest delay, frames"},
      {"DLYDWELL", 'D', 0, params.delay.dwell_frames, "", "mean commands a drawn delay holds"},
      {"SLMWMIN", 'L', params.slm.window_min, 0.0, "", "lowest SLM gray level used"},
      {"SLMWMAX", 'L', params.slm.window_max, 0.0, "", "highest SLM gray level used"},
      {"SLMRANGE", 'D', 0, params.slm.range_lambda_d, "", "PSF shift of one SLM unit, lambda/D"},
      {"SLMNONLIN", 'D', 0, params.slm.nonlinearity, "", "cubic bend of the SLM response"},
      {"SLMRESP", 'D', 0, params.slm.response, "", "fraction of a change the SLM completes per frame"}};
  Stream cog = make(name(params.streams.cog), {2, 1}, DataType::f32, static_cast<int>(cog_keywords.size()));
  for (std::size_t k = 0; k < cog_keywords.size(); ++k) cog.set_keyword(static_cast<int>(k), cog_keywords[k]);

  // The physics, and the camera image model if asked for.
  BenchPhysics physics(scenario, params);
  physics.reset(options.seed);
  std::unique_ptr<optics::TipTiltImager> imager;
  double peak = 1.0;
  Rng image_rng = RandomStreams(options.seed).stream("camera_image_noise");
  std::vector<double> image_values;
  if (image) {
    optics::OpticsParams op;
    op.pupil_samples = 32;
    op.focal_q = params.camera.pixels_per_lambda_d;
    op.focal_num_airy = static_cast<double>(pixels) / (2.0 * op.focal_q);
    imager = std::make_unique<optics::TipTiltImager>(op);
    peak = imager->image(0.0, 0.0).maxCoeff();
    image_values.assign(static_cast<std::size_t>(pixels) * pixels, 0.0);
  }

  EmulatorReport report;
  report.episodes = 1;
  const double to_lambda_d = params.command_scale();
  const std::int64_t period_ns = static_cast<std::int64_t>(std::llround(1e9 / rate_hz));
  const auto lockstep_timeout =
      std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(options.lockstep_timeout_s * 1e9)));
  std::int64_t next_ns = monotonic_ns();
  std::uint64_t seen_command = command.cnt0();
  std::uint64_t seen_reset = reset ? reset->cnt0() : 0;
  bool requested_episodes = false;
  double episode_id = -1.0;  // episodes started by the emulator are -1, -2, ...; requested ones carry the request id
  std::uint64_t own_episodes = 0;
  std::array<double, 2> command_units{0.0, 0.0};
  std::array<double, 2> cog_units{0.0, 0.0};
  std::array<double, kTruthValues> truth_values{};
  std::array<std::byte, 16> request{};

  for (std::uint64_t k = 0; options.frames == 0 || k < options.frames; ++k) {
    if (stopped(options)) break;

    // Keep time, or wait for the controller's answer to the previous frame.
    if (options.lockstep) {
      // In slices, so that a stop request is seen within 50 ms.
      if (k > 0) {
        WaitStatus w = WaitStatus::timeout;
        for (auto left = lockstep_timeout; left.count() > 0 && w == WaitStatus::timeout && !stopped(options);
             left -= kWaitSlice) {
          w = command.wait_for_update(seen_command, std::min(left, kWaitSlice));
        }
        if (w == WaitStatus::timeout) ++report.lockstep_timeouts;
      }
    } else {
      sleep_until_ns(next_ns);
      next_ns += period_ns;
      if (const std::int64_t late = monotonic_ns() - next_ns; late > period_ns) {
        ++report.overruns;
        next_ns = monotonic_ns() + period_ns;
      }
    }
    if (stopped(options)) break;

    // A new episode: on request, or by itself every episode_length frames.
    if (reset && reset->cnt0() != seen_reset) {
      const ReadResult r = reset->read_bytes(request);
      if (r.ok) {
        seen_reset = r.cnt0;
        std::uint64_t id = 0, seed = 0;
        std::memcpy(&id, request.data(), 8);
        std::memcpy(&seed, request.data() + 8, 8);
        physics.reset(seed);
        episode_id = static_cast<double>(id);
        requested_episodes = true;
        ++report.episodes;
      }
    } else if (!requested_episodes &&
               physics.current().frame + 1 >= static_cast<std::uint64_t>(scenario.loop.episode_length) &&
               physics.current().frame != static_cast<std::uint64_t>(-1)) {
      ++own_episodes;
      physics.reset(options.seed + own_episodes);
      episode_id = -1.0 - static_cast<double>(own_episodes);
      ++report.episodes;
    }

    // The newest command, then the frame.
    const ReadResult c = command.read(command_units);
    const bool fresh = c.ok && c.cnt0 != seen_command;
    if (c.ok) seen_command = c.cnt0;
    if (fresh) ++report.commands;
    const Eigen::Vector2d command_lambda_d(command_units[0] * to_lambda_d, command_units[1] * to_lambda_d);
    const BenchFrame& f = physics.advance(command_lambda_d, fresh);
    if (f.clipped) ++report.clipped_frames;
    const double acquired = stream_clock_s();

    // Publish: truth and image first, the centre of gravity last.
    if (truth) {
      truth_values = {static_cast<double>(f.frame), episode_id, f.disturbance[0], f.disturbance[1], f.correction[0],
                      f.correction[1], f.shift[0], f.shift[1], static_cast<double>(f.delay_frames),
                      f.clipped ? 1.0 : 0.0, static_cast<double>(k), static_cast<double>(cog.cnt0() + 1)};
      truth->write(truth_values, acquired);
    }
    if (image) {
      const Eigen::MatrixXd& psf = imager->image(f.shift[0], f.shift[1]);
      for (std::uint32_t j = 0; j < pixels; ++j) {
        for (std::uint32_t i = 0; i < pixels; ++i) {
          image_values[j * pixels + i] =
              psf(j, i) / peak + params.camera.read_noise * standard_normal(image_rng);
        }
      }
      image->write(image_values, acquired);
    }
    cog_units = {f.observation[0] / params.cog_lambda_d_per_unit, f.observation[1] / params.cog_lambda_d_per_unit};
    cog.write(cog_units, acquired);
    ++report.frames;
    if (options.on_frame) options.on_frame(report.frames);

    // Fault injection: the bench stops publishing for a while.
    if (options.stall_after > 0 && k + 1 == options.stall_after && options.stall_s > 0.0) {
      const std::int64_t until = monotonic_ns() + static_cast<std::int64_t>(options.stall_s * 1e9);
      while (monotonic_ns() < until && !stopped(options)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      next_ns = monotonic_ns();
    }
  }
  return report;
}

}  // namespace aorl::lab
