#pragma once
// Per-episode telemetry of a bench run, as a FITS binary table (cfitsio), one file per episode. The table's columns x
// and y are the pseudo-open-loop disturbance, so the file is a recording that the replay disturbance source
// ([disturbance.replay] file = "episode_000001.fits") plays back: a policy can be trained offline on data taken with
// another controller.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace aorl::lab {

/// Column indices of the telemetry table; row t is frame t of the episode (frame 0 is what reset() returned).
enum TelemetryColumn : int {
  kColFrame = 0,   ///< Frame within the episode.
  kColTime,        ///< Acquisition time since frame 0, s.
  kColUnixTime,    ///< Acquisition time, Unix s.
  kColCnt0,        ///< cnt0 of the COG stream for this frame.
  kColObsX,        ///< o_t, lambda/D.
  kColObsY,
  kColCmdX,        ///< a_t, the incremental command computed at frame t after clipping, rad RMS (0 on the last row).
  kColCmdY,
  kColDmX,         ///< DM_t, the corrector position commanded before frame t, rad RMS.
  kColDmY,
  kColReward,      ///< r_t = -|o_t|^2 / b^2.
  kColPolX,        ///< x: pseudo-open-loop disturbance o_t + DM_{t-tau+1} / c (tau = loop.lag_frames), lambda/D.
  kColPolY,        ///< y.
  kColTrueDistX,   ///< The emulator's true disturbance d_t, lambda/D (NaN on a real bench).
  kColTrueDistY,
  kColTrueResX,    ///< The emulator's true residual s_t, lambda/D (NaN on a real bench).
  kColTrueResY,
  kColLatency,     ///< Time from acquisition to reception by the environment, s.
  kColStall,       ///< 1 if the bench stalled (timeouts) before this frame, else 0.
  kColMissed,      ///< Frames the bench published before this one that the environment skipped.
  kTelemetryColumns
};

/// The column names, in TelemetryColumn order.
const std::vector<std::string>& telemetry_column_names();

/// Header keywords written with each episode.
struct TelemetryHeader {
  std::string scenario;
  std::string prefix;
  std::uint64_t episode = 0;
  std::uint64_t seed = 0;
  double rate_hz = 0.0;
  int lag_frames = 0;
  double reward_scale = 0.0;
  double command_lambda_d_per_unit = 0.0;
  bool truth = false;
  bool complete = false;   ///< The episode ran to its end (false: written during a stall or cut short).
};

/// Holds one episode's rows (preallocated) and writes them.
class EpisodeRecorder {
 public:
  /// `capacity`: the most rows an episode can have (episode_length + 1).
  explicit EpisodeRecorder(std::size_t capacity);

  /// Starts a new episode (clears the rows; no allocation).
  void begin();

  /// The row of frame t, for filling in; nullptr beyond the capacity. Rows beyond the last one touched are not written.
  double* row(std::size_t t);

  /// Number of rows recorded.
  std::size_t rows() const { return rows_; }

  /// Writes the rows to `file` (replacing it). Throws aorl::Error naming the file.
  void write(const std::filesystem::path& file, const TelemetryHeader& header) const;

  /// The recorded rows (rows() x kTelemetryColumns).
  Eigen::MatrixXd table() const { return data_.topRows(static_cast<Eigen::Index>(rows_)); }

 private:
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> data_;
  std::size_t rows_ = 0;
};

/// The file name of episode `index` in a telemetry folder: episode_000042.fits.
std::filesystem::path episode_file(const std::filesystem::path& dir, std::uint64_t index);

/// The highest index of the episode files (episode_file()) in `dir`, 0 when it has none or does not exist: a run
/// recording into a folder that holds episodes (a resumed training) numbers its own after them.
std::uint64_t last_episode_index(const std::filesystem::path& dir);

}  // namespace aorl::lab
