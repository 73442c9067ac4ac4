#pragma once
// A closed-loop environment that talks to a lab bench only through ImageStreamIO streams: the same controllers and the
// same RL learner that run on the simulator run on the bench (or on `aorl bench-emulator`) unchanged.
//
// One frame, as in loop::Environment (tau is the bench's delay, unknown to the environment):
//   step(a_t): a_t clipped to +-loop.action_limit_rad; DM_{t+1} = clip(DM_t + a_t, +-loop.stroke_limit_rad) is written
//   to the command stream (in command units: DM / (pi/2) / command scale); then the next COG frame (cnt0 beyond the
//   last one returned) is awaited and returned as o_{t+1} with r_{t+1} = -|o_{t+1}|^2 / b^2.
//   reset(seed): DM = 0 is written and held for bench.settle_frames frames; if the bench has a reset stream (the
//   emulator) the episode request [id, seed] is sent and the first frame of that episode is o_0, else the next frame.
// Step::residual and Step::disturbance are the emulator's truth when it publishes one for that frame, else o_t and the
// pseudo-open-loop estimate o_t + DM_{t-tau+1} / c with tau = loop.lag_frames.
//
// Faults (counted in faults(), never thrown from step()):
// - A frame that does not come within bench.timeout_s is a timeout. The environment keeps waiting: the corrector holds
//   the last position written (a valid, clipped one), the learner that called step() is paused, and the episode's
//   telemetry so far is written to disk. on_stall() callbacks run at every timeout.
// - A bench that vanished and came back (its stream files re-created) is reconnected; the held position is written to
//   the new command stream at once.
// - When frames come again the step returns the first new frame with done = true: the episode is cut at the outage
//   (the data before it are all kept) and the next reset() starts cleanly.
// - With bench.max_outage_s > 0 the wait ends after that long: the step returns done = true, runaway = true and the
//   last observation. A stop_waiting_if() predicate (a stop request) ends it too, with runaway = false.
// Construction waits up to bench.connect_timeout_s for the COG and command streams, then throws aorl::Error naming
// them and the stream folder.

#include <array>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "aorl/config/scenario.hpp"
#include "aorl/lab/bench_config.hpp"
#include "aorl/lab/stream.hpp"
#include "aorl/lab/telemetry.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::lab {

/// Fault and timing counters of a bench environment.
struct BenchFaults {
  std::uint64_t timeouts = 0;          ///< Waits for a frame that ran out (bench.timeout_s each).
  std::uint64_t outages = 0;           ///< Stalls (one or more timeouts in a row) that ended with the bench back.
  std::uint64_t reconnects = 0;        ///< Times the streams were reopened after the bench re-created them.
  std::uint64_t gave_up = 0;           ///< Waits abandoned after bench.max_outage_s.
  std::uint64_t interrupted = 0;       ///< Waits abandoned because the stop_waiting_if() predicate said so.
  std::uint64_t missed_frames = 0;     ///< Frames the bench published that were never returned (late controller).
  std::uint64_t torn_reads = 0;        ///< Copies discarded because the bench wrote during them.
  std::uint64_t truth_mismatches = 0;  ///< Frames whose truth record was of another frame (estimate used instead).
  std::uint64_t telemetry_errors = 0;  ///< Telemetry files that could not be written (see last_error).
  std::uint64_t frames = 0;            ///< Frames returned by reset() and step().
  std::uint64_t valid_frames = 0;      ///< Of those, frames the bench published with a finite centre of gravity
                                       ///< (the others repeat the last observation after a timeout or give-up).
  double longest_outage_s = 0.0;       ///< Longest stall, s.
  bool stalled = false;                ///< A stall is in progress (true inside on_stall callbacks).
  std::string last_error;              ///< The last telemetry or reconnection problem.
};

class BenchEnvironment final : public loop::Environment {
 public:
  /// Connects to the bench whose streams are named by params.streams with {prefix} = `prefix`.
  BenchEnvironment(const config::Scenario& scenario, const BenchParams& params, const std::string& prefix);
  ~BenchEnvironment() override;

  BenchEnvironment(const BenchEnvironment&) = delete;
  BenchEnvironment& operator=(const BenchEnvironment&) = delete;

  std::size_t observation_size() const override { return 2; }
  std::size_t action_size() const override { return 2; }
  double action_limit() const override { return scenario_.loop.action_limit_rad; }
  std::size_t episode_length() const override { return static_cast<std::size_t>(scenario_.loop.episode_length); }
  double rate_hz() const override { return scenario_.loop.rate_hz; }

  const Eigen::VectorXd& reset(std::uint64_t seed) override;
  const loop::Step& step(const Eigen::Ref<const Eigen::VectorXd>& action) override;
  const loop::Step& current() const override { return step_; }

  /// Fault counters so far.
  const BenchFaults& faults() const { return faults_; }

  /// Adds a callback run at every timeout while the bench is stalled (e.g. to log, or to checkpoint a learner).
  void on_stall(std::function<void(const BenchFaults&)> callback);

  /// A predicate polled at every timeout while the bench is stalled (e.g. "a stop was requested"): when it returns
  /// true the wait ends and the step returns done = true with runaway = false and the last observation again (the
  /// episode is cut as at an outage, nothing collected before is lost). Replaces any earlier predicate.
  void stop_waiting_if(std::function<bool()> predicate);

  /// Whether the bench publishes its truth (the emulator does, a real bench does not).
  bool has_truth() const { return truth_.has_value(); }

  /// Writes the current episode's telemetry now (it is also written at every reset, stall and at destruction).
  void flush_telemetry();

  /// The frame index within the episode (0 after reset).
  std::size_t frame() const { return frame_; }

  const BenchParams& params() const { return params_; }
  /// The keywords of the bench's COG stream: the emulator's scenario, delay and SLM; a real bench's own choice.
  std::vector<StreamKeyword> bench_keywords() const { return cog_->info().keyword_list; }
  const std::string& prefix() const { return prefix_; }

 private:
  struct Received {
    bool ok = false;
    bool outage = false;   // a stall or reconnection happened before this frame
    bool gave_up = false;
    bool interrupted = false;  // the stop_waiting_if() predicate ended the wait
    bool abandoned() const { return gave_up || interrupted; }
  };

  void connect(std::chrono::duration<double> timeout);
  bool reconnect();
  void send_command();
  Received next_frame();
  void fill_step(const Received& r);
  void record_frame(const Received& r);
  void write_telemetry(bool complete);

  config::Scenario scenario_;
  BenchParams params_;
  std::string prefix_;
  std::string cog_name_, command_name_, truth_name_, reset_name_;
  std::optional<Stream> cog_, command_, truth_, reset_;
  double command_units_per_rad_ = 0.0;

  loop::Step step_;
  Eigen::VectorXd position_;           // DM, rad RMS
  Eigen::MatrixXd history_;            // positions of the last lag_frames frames, for the pseudo open loop
  std::size_t frame_ = 0;
  std::uint64_t last_cnt0_ = 0;
  std::uint64_t missed_before_ = 0;
  std::uint64_t request_id_ = 0;
  std::uint64_t episode_index_ = 0;
  std::uint64_t episode_seed_ = 0;
  bool episode_open_ = false;
  double episode_t0_ = 0.0;
  double acquisition_s_ = 0.0;
  double received_s_ = 0.0;
  std::array<double, 2> cog_values_{};
  std::array<double, 2> command_values_{};
  std::array<double, 12> truth_values_{};
  bool truth_valid_ = false;
  BenchFaults faults_;
  std::vector<std::function<void(const BenchFaults&)>> stall_callbacks_;
  std::function<bool()> stop_waiting_;
  std::unique_ptr<EpisodeRecorder> recorder_;
  std::filesystem::path telemetry_dir_;
};

/// The bench environment for `scenario` (its [bench] table) on the streams with prefix `prefix`. This is the one call
/// that `aorl train`, `aorl evaluate` and `aorl simulate` need for --bench PREFIX.
std::unique_ptr<loop::Environment> make_bench_environment(const config::Scenario& scenario, const std::string& prefix);

/// For a command-line run with --bench PREFIX writing to `out_dir`: the bench environment, recording its telemetry in
/// out_dir/bench_telemetry unless the scenario's bench.telemetry_dir names a folder, with the resolved [bench] table
/// written to out_dir/bench.toml.
std::unique_ptr<BenchEnvironment> open_bench_for_run(const config::Scenario& scenario, const std::string& prefix,
                                                     const std::filesystem::path& out_dir);

/// Throws aorl::Error when a run on the bench `prefix` had no valid frame (nothing wrote its streams, or only
/// non-finite values): its RMS would be that of a held observation, not of the loop.
void require_valid_frames(const BenchFaults& faults, const std::string& prefix);

/// The fault counters as JSON, for summary files.
nlohmann::json faults_json(const BenchFaults& faults);

}  // namespace aorl::lab
