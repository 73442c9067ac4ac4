#include "aorl/lab/bench_env.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <span>
#include <thread>

#include <fmt/format.h>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/lab/emulator.hpp"

namespace aorl::lab {
namespace {

double monotonic_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::chrono::nanoseconds seconds_ns(double s) {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(s * 1e9)));
}

}  // namespace

BenchEnvironment::BenchEnvironment(const config::Scenario& scenario, const BenchParams& params,
                                   const std::string& prefix)
    : scenario_(scenario), params_(params), prefix_(prefix) {
  cog_name_ = stream_name(params.streams.cog, prefix);
  command_name_ = stream_name(params.streams.command, prefix);
  truth_name_ = params.streams.truth.empty() ? std::string() : stream_name(params.streams.truth, prefix);
  reset_name_ = params.streams.reset.empty() ? std::string() : stream_name(params.streams.reset, prefix);
  command_units_per_rad_ = 1.0 / (units::kRadPerLambdaD * params.command_scale());

  for (Eigen::VectorXd* v : {&step_.observation, &step_.residual, &step_.disturbance, &step_.correction,
                             &step_.applied}) {
    *v = Eigen::VectorXd::Zero(2);
  }
  position_ = Eigen::VectorXd::Zero(2);
  history_ = Eigen::MatrixXd::Zero(2, std::max(1, scenario.loop.lag_frames));
  if (!params.telemetry_dir.empty()) {
    telemetry_dir_ = std::filesystem::absolute(params.telemetry_dir);
    recorder_ = std::make_unique<EpisodeRecorder>(episode_length() + 1);
    episode_index_ = last_episode_index(telemetry_dir_);  // after the episodes recorded there, never over them
  }
  connect(std::chrono::duration<double>(params.connect_timeout_s));
}

BenchEnvironment::~BenchEnvironment() {
  try {
    if (episode_open_) write_telemetry(frame_ >= episode_length());
    if (params_.zero_on_close && command_ && !command_->replaced()) {
      position_.setZero();
      send_command();
    }
  } catch (...) {
    // Closing must not throw; the telemetry error, if any, is in faults().
  }
}

void BenchEnvironment::connect(std::chrono::duration<double> timeout) {
  const double deadline = monotonic_s() + timeout.count();
  std::string why_cog, why_command;
  while (true) {
    if (!cog_) cog_ = Stream::try_open(cog_name_, &why_cog);
    if (!command_) command_ = Stream::try_open(command_name_, &why_command);
    if (cog_ && command_) break;
    if (monotonic_s() >= deadline) {
      fail("bench '{}': no stream {} ({}) and {} ({}) in {} within {} s; is the bench (or `aorl bench-emulator "
           "--prefix {}`) running, and MILK_SHM_DIR the same for both?",
           prefix_, cog_name_, cog_ ? "found" : why_cog, command_name_, command_ ? "found" : why_command,
           Stream::directory().string(), timeout.count(), prefix_);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (cog_->frame_elements() < 2) fail("bench '{}': stream {} has {} values, the COG needs 2", prefix_, cog_name_,
                                       cog_->frame_elements());
  if (command_->frame_elements() < 2) {
    fail("bench '{}': stream {} has {} values, the tip/tilt command needs 2", prefix_, command_name_,
         command_->frame_elements());
  }
  // The optional streams of the emulator (a real bench has neither).
  if (!truth_name_.empty()) truth_ = Stream::try_open(truth_name_);
  if (truth_ && truth_->frame_elements() < static_cast<std::size_t>(kTruthValues)) truth_.reset();
  if (!reset_name_.empty()) reset_ = Stream::try_open(reset_name_);
  if (reset_ && (reset_->type() != DataType::u64 || reset_->frame_elements() < 2)) reset_.reset();
  last_cnt0_ = cog_->cnt0();
  cog_->flush_semaphore();
}

bool BenchEnvironment::reconnect() {
  std::optional<Stream> cog = Stream::try_open(cog_name_);
  std::optional<Stream> command = Stream::try_open(command_name_);
  if (!cog || !command || cog->frame_elements() < 2 || command->frame_elements() < 2) return false;
  cog_ = std::move(cog);
  command_ = std::move(command);
  truth_.reset();
  reset_.reset();
  if (!truth_name_.empty()) truth_ = Stream::try_open(truth_name_);
  if (truth_ && truth_->frame_elements() < static_cast<std::size_t>(kTruthValues)) truth_.reset();
  if (!reset_name_.empty()) reset_ = Stream::try_open(reset_name_);
  if (reset_ && (reset_->type() != DataType::u64 || reset_->frame_elements() < 2)) reset_.reset();
  last_cnt0_ = cog_->cnt0();
  cog_->flush_semaphore();
  send_command();  // the new bench holds the last position too
  return true;
}

void BenchEnvironment::on_stall(std::function<void(const BenchFaults&)> callback) {
  stall_callbacks_.push_back(std::move(callback));
}

void BenchEnvironment::stop_waiting_if(std::function<bool()> predicate) { stop_waiting_ = std::move(predicate); }

void BenchEnvironment::send_command() {
  command_values_ = {position_[0] * command_units_per_rad_, position_[1] * command_units_per_rad_};
  command_->write(command_values_);
}

BenchEnvironment::Received BenchEnvironment::next_frame() {
  Received r;
  const auto timeout = seconds_ns(params_.timeout_s);
  bool stalled = false;
  double stall_start = 0.0;
  double attempt_start = monotonic_s();
  // The stall is over (the bench is back, or the wait is abandoned): counters, and the episode is cut here.
  const auto end_stall = [&](std::uint64_t& counter) {
    ++counter;
    faults_.longest_outage_s = std::max(faults_.longest_outage_s, monotonic_s() - stall_start);
    faults_.stalled = false;
    r.outage = true;
  };
  while (true) {
    bool timed_out = cog_->wait_for_update(last_cnt0_, timeout) == WaitStatus::timeout;
    if (!timed_out) {
      const ReadResult got = cog_->read(cog_values_, 100);
      faults_.torn_reads += static_cast<std::uint64_t>(got.retries);
      if (got.ok && got.cnt0 != last_cnt0_) {
        missed_before_ = got.cnt0 > last_cnt0_ + 1 ? got.cnt0 - last_cnt0_ - 1 : 0;
        last_cnt0_ = got.cnt0;
        acquisition_s_ = got.acquisition_time_s;
        received_s_ = stream_clock_s();
        // The truth record goes with this frame only if it names this COG cnt0.
        truth_valid_ = false;
        if (truth_) {
          const ReadResult t = truth_->read(truth_values_);
          truth_valid_ = t.ok && truth_values_[kTruthCogCnt0] == static_cast<double>(got.cnt0);
          if (!truth_valid_) ++faults_.truth_mismatches;
        }
        if (stalled) end_stall(faults_.outages);
        r.ok = true;
        return r;
      }
      // No consistent frame: a writer that died inside a write leaves `write` set. After timeout_s that is a stall.
      if (!got.ok) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      timed_out = monotonic_s() - attempt_start >= params_.timeout_s;
      if (!timed_out) continue;
    }

    // Timeout: the bench is stalled or gone. Hold the corrector, keep the data, wait on.
    attempt_start = monotonic_s();
    ++faults_.timeouts;
    if (!stalled) {
      stalled = true;
      stall_start = monotonic_s();
      faults_.stalled = true;
      write_telemetry(false);
    }
    for (const auto& callback : stall_callbacks_) callback(faults_);
    if ((cog_->replaced() || command_->replaced()) && reconnect()) {
      ++faults_.reconnects;
      r.outage = true;
      continue;
    }
    if (stop_waiting_ && stop_waiting_()) {
      end_stall(faults_.interrupted);
      r.interrupted = true;
      return r;
    }
    if (params_.max_outage_s > 0.0 && monotonic_s() - stall_start >= params_.max_outage_s) {
      end_stall(faults_.gave_up);
      r.gave_up = true;
      return r;
    }
  }
}

const Eigen::VectorXd& BenchEnvironment::reset(std::uint64_t seed) {
  if (episode_open_) write_telemetry(frame_ >= episode_length());

  // Corrector to zero, held while the bench's delay line empties.
  position_.setZero();
  history_.setZero();
  step_.applied.setZero();
  for (int i = 0; i < params_.settle_frames; ++i) {
    last_cnt0_ = cog_->cnt0();
    send_command();
    if (next_frame().abandoned()) break;
  }

  // Ask the emulator for a new episode and take its first frame; a real bench just gives the next frame.
  last_cnt0_ = cog_->cnt0();
  Received r;
  if (reset_) {
    ++request_id_;
    std::array<std::uint64_t, 2> request{request_id_, seed};
    reset_->write_bytes(std::as_bytes(std::span(request)));
    send_command();
    for (int tries = 0; tries < params_.settle_frames + 20; ++tries) {
      r = next_frame();
      if (r.abandoned() || !truth_ ||
          (truth_valid_ && truth_values_[kTruthEpisode] == static_cast<double>(request_id_))) {
        break;
      }
      send_command();
    }
  } else {
    send_command();
    r = next_frame();
  }

  frame_ = 0;
  ++episode_index_;
  episode_seed_ = seed;
  episode_open_ = true;
  episode_t0_ = acquisition_s_;
  missed_before_ = 0;
  if (recorder_) recorder_->begin();
  step_.correction.setZero();
  step_.done = false;
  fill_step(r);
  step_.runaway = r.gave_up;
  record_frame(r);
  ++faults_.frames;
  if (r.ok && step_.observation.allFinite()) ++faults_.valid_frames;
  return step_.observation;
}

const loop::Step& BenchEnvironment::step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  // act: clip the command, move the commanded corrector position, send it.
  const double limit = scenario_.loop.action_limit_rad;
  bool clipped = false;
  for (Eigen::Index i = 0; i < 2; ++i) {
    const double a = std::isfinite(action[i]) ? action[i] : 0.0;
    step_.applied[i] = std::clamp(a, -limit, limit);
    position_[i] += step_.applied[i];
    if (const double stroke = scenario_.loop.stroke_limit_rad; stroke > 0.0 && std::abs(position_[i]) > stroke) {
      position_[i] = std::clamp(position_[i], -stroke, stroke);
      clipped = true;
    }
  }
  if (recorder_) {
    if (double* row = recorder_->row(frame_)) {
      row[kColCmdX] = step_.applied[0];
      row[kColCmdY] = step_.applied[1];
    }
  }
  send_command();

  // sense: the next frame the bench publishes.
  const Received r = next_frame();
  ++frame_;
  fill_step(r);
  step_.runaway = clipped || r.gave_up;
  step_.done = frame_ >= episode_length() || r.outage;
  record_frame(r);
  ++faults_.frames;
  if (r.ok && step_.observation.allFinite()) ++faults_.valid_frames;
  return step_;
}

void BenchEnvironment::fill_step(const Received&) {
  const double scale = params_.cog_lambda_d_per_unit;
  step_.observation[0] = cog_values_[0] * scale;
  step_.observation[1] = cog_values_[1] * scale;
  const double b = scenario_.reward.scale;
  step_.reward = -step_.observation.squaredNorm() / (b * b);
  step_.correction = position_;

  // The corrector positions of the last lag_frames frames: P_t now, P_{t-tau+1} the one the bench shows (nominally).
  const auto lag = history_.cols();
  history_.col(static_cast<Eigen::Index>(frame_ % static_cast<std::size_t>(lag))) = position_;
  const Eigen::Index shown = static_cast<Eigen::Index>((frame_ + 1) % static_cast<std::size_t>(lag));
  if (truth_valid_) {
    step_.disturbance[0] = truth_values_[kTruthDistX];
    step_.disturbance[1] = truth_values_[kTruthDistY];
    step_.residual[0] = truth_values_[kTruthResX];
    step_.residual[1] = truth_values_[kTruthResY];
  } else {
    step_.residual = step_.observation;
    for (Eigen::Index i = 0; i < 2; ++i) {
      step_.disturbance[i] = step_.observation[i] + units::rad_to_lambda_d(history_(i, shown));
    }
  }
}

void BenchEnvironment::record_frame(const Received& r) {
  if (!recorder_) return;
  double* row = recorder_->row(frame_);
  if (!row) return;
  const auto lag = history_.cols();
  const Eigen::Index shown = static_cast<Eigen::Index>((frame_ + 1) % static_cast<std::size_t>(lag));
  row[kColFrame] = static_cast<double>(frame_);
  row[kColTime] = acquisition_s_ - episode_t0_;
  row[kColUnixTime] = acquisition_s_;
  row[kColCnt0] = static_cast<double>(last_cnt0_);
  row[kColObsX] = step_.observation[0];
  row[kColObsY] = step_.observation[1];
  row[kColCmdX] = 0.0;  // set by the next step
  row[kColCmdY] = 0.0;
  row[kColDmX] = position_[0];
  row[kColDmY] = position_[1];
  row[kColReward] = step_.reward;
  row[kColPolX] = step_.observation[0] + units::rad_to_lambda_d(history_(0, shown));
  row[kColPolY] = step_.observation[1] + units::rad_to_lambda_d(history_(1, shown));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  row[kColTrueDistX] = truth_valid_ ? truth_values_[kTruthDistX] : nan;
  row[kColTrueDistY] = truth_valid_ ? truth_values_[kTruthDistY] : nan;
  row[kColTrueResX] = truth_valid_ ? truth_values_[kTruthResX] : nan;
  row[kColTrueResY] = truth_valid_ ? truth_values_[kTruthResY] : nan;
  row[kColLatency] = received_s_ - acquisition_s_;
  row[kColStall] = r.outage ? 1.0 : 0.0;
  row[kColMissed] = static_cast<double>(missed_before_);
}

void BenchEnvironment::write_telemetry(bool complete) {
  if (!recorder_ || recorder_->rows() == 0 || !episode_open_) return;
  TelemetryHeader h;
  h.scenario = scenario_.name;
  h.prefix = prefix_;
  h.episode = episode_index_;
  h.seed = episode_seed_;
  h.rate_hz = scenario_.loop.rate_hz;
  h.lag_frames = static_cast<int>(history_.cols());
  h.reward_scale = scenario_.reward.scale;
  h.command_lambda_d_per_unit = params_.command_scale();
  h.truth = truth_.has_value();
  h.complete = complete;
  try {
    recorder_->write(episode_file(telemetry_dir_, episode_index_), h);
  } catch (const std::exception& e) {
    ++faults_.telemetry_errors;
    faults_.last_error = e.what();
  }
}

void BenchEnvironment::flush_telemetry() { write_telemetry(frame_ >= episode_length()); }

std::unique_ptr<loop::Environment> make_bench_environment(const config::Scenario& scenario, const std::string& prefix) {
  return std::make_unique<BenchEnvironment>(scenario, parse_bench_params(scenario), prefix);
}

std::unique_ptr<BenchEnvironment> open_bench_for_run(const config::Scenario& scenario, const std::string& prefix,
                                                     const std::filesystem::path& out_dir) {
  BenchParams params = parse_bench_params(scenario);
  if (params.telemetry_dir.empty()) params.telemetry_dir = (out_dir / "bench_telemetry").string();
  auto bench = std::make_unique<BenchEnvironment>(scenario, params, prefix);
  std::ofstream file(out_dir / "bench.toml");
  if (!file) fail("{}: cannot write", (out_dir / "bench.toml").string());
  file << "# The [bench] table of this run, every key resolved; prefix " << prefix << ".\n"
       << "# Streams, timeouts, settling and scales are what this run used; slm, delay and camera describe a\n"
       << "# bench only to an emulator started from this table: the bench's own keywords are at the end.\n"
       << bench_params_toml(params) << "\n";
  const std::vector<StreamKeyword> keywords = bench->bench_keywords();
  file << "# The keywords of the bench's COG stream (" << keywords.size() << "):\n";
  for (const StreamKeyword& k : keywords) {
    file << fmt::format("#   {:<15} = {}  / {}\n", k.name, keyword_value_text(k), k.comment);
  }
  return bench;
}

void require_valid_frames(const BenchFaults& f, const std::string& prefix) {
  if (f.frames == 0 || f.valid_frames > 0) return;
  fail("--bench {}: none of the {} frames was a valid one from the bench ({} timeouts, {} waits given up, {} torn "
       "reads): is the bench (or `aorl bench-emulator --prefix {}`) running, and its centre-of-gravity stream finite?",
       prefix, f.frames, f.timeouts, f.gave_up, f.torn_reads, prefix);
}

nlohmann::json faults_json(const BenchFaults& f) {
  return {{"frames", f.frames},
          {"valid_frames", f.valid_frames},
          {"timeouts", f.timeouts},
          {"outages", f.outages},
          {"reconnects", f.reconnects},
          {"gave_up", f.gave_up},
          {"interrupted", f.interrupted},
          {"missed_frames", f.missed_frames},
          {"torn_reads", f.torn_reads},
          {"truth_mismatches", f.truth_mismatches},
          {"telemetry_errors", f.telemetry_errors},
          {"longest_outage_s", f.longest_outage_s},
          {"last_error", f.last_error}};
}

}  // namespace aorl::lab
