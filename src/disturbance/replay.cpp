// Replay of recorded tip/tilt telemetry from CSV or FITS.

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <string_view>
#include <system_error>

#include <fmt/format.h>

#include "aorl/core/error.hpp"
#include "aorl/disturbance/sources.hpp"
#include "aorl/io/files.hpp"

namespace aorl::disturbance {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string_view text) {
  std::string result(text);
  std::transform(result.begin(), result.end(), result.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return result;
}

bool ends_with(std::string_view text, std::string_view suffix) {
  return text.size() >= suffix.size() && text.substr(text.size() - suffix.size()) == suffix;
}

bool is_fits(const fs::path& file) {
  std::string name = lower(file.filename().string());
  if (ends_with(name, ".gz")) name.resize(name.size() - 3);
  return ends_with(name, ".fits") || ends_with(name, ".fit") || ends_with(name, ".fts");
}

// The indices of the columns named x and y (any case), or -1 each.
std::array<int, 2> find_xy(const std::vector<std::string>& names) {
  std::array<int, 2> found{-1, -1};
  for (std::size_t c = 0; c < names.size(); ++c) {
    const std::string name = lower(names[c]);
    if (name == "x" && found[0] < 0) found[0] = static_cast<int>(c);
    if (name == "y" && found[1] < 0) found[1] = static_cast<int>(c);
  }
  return found;
}

// The index of the time column (t_s, time_s, t or time, any case), or -1.
int find_time(const std::vector<std::string>& names) {
  for (std::size_t c = 0; c < names.size(); ++c) {
    const std::string name = lower(names[c]);
    if (name == "t_s" || name == "time_s" || name == "t" || name == "time") return static_cast<int>(c);
  }
  return -1;
}

// Checks a time column: finite and strictly increasing. (Gaps are not refused: a bench's telemetry is stamped with
// the time each frame arrived, whose steps vary by several times their mean.)
// `where(r)` names row r in messages (a line of a CSV file, a row of a FITS table).
template <typename Where>
void check_times(const fs::path& file, const std::vector<double>& t, Where&& where) {
  for (std::size_t r = 0; r < t.size(); ++r) {
    if (!std::isfinite(t[r])) fail("{}: {}: time {} is not finite", file.string(), where(r), t[r]);
    if (r > 0 && !(t[r] > t[r - 1])) {
      fail("{}: {}: time {} s does not follow {} s (times must increase strictly: out of order or duplicated)",
           file.string(), where(r), t[r], t[r - 1]);
    }
  }
}

// A recording sampled at a regular step (nine steps in ten within 1 % of the median step) in which one step is 1.5
// times the median or more has lost frames: played one sample per frame, everything after the gap would be early.
// Irregular time stamps (a bench's arrival times, which vary by several times their mean step) are not judged.
void check_no_dropped_frame(const fs::path& file, const Eigen::VectorXd& t) {
  std::vector<double> steps(static_cast<std::size_t>(t.size() - 1));
  for (std::size_t r = 0; r < steps.size(); ++r) {
    steps[r] = t(static_cast<Eigen::Index>(r) + 1) - t(static_cast<Eigen::Index>(r));
  }
  std::vector<double> sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
  const double median = sorted[sorted.size() / 2];
  const auto regular = static_cast<std::size_t>(std::count_if(
      steps.begin(), steps.end(), [median](double d) { return std::abs(d - median) <= 0.01 * median; }));
  if (10 * regular < 9 * steps.size()) return;
  for (std::size_t r = 0; r < steps.size(); ++r) {
    if (steps[r] >= 1.5 * median) {
      fail("{}: frames {} and {} (t_s {:.9g} and {:.9g}) are {:.3g} steps apart in a recording sampled every {:.6g} s: "
           "frames were dropped there; fill the gap (e.g. interpolate) or cut the recording",
           file.string(), r, r + 1, t(static_cast<Eigen::Index>(r)), t(static_cast<Eigen::Index>(r) + 1),
           steps[r] / median, median);
    }
  }
}

TiptiltRecording read_csv_series(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) fail("{}: cannot open the tip/tilt recording", file.string());

  std::vector<std::string> names;
  std::array<int, 2> columns{-1, -1};
  int time_column = -1;
  bool header_done = false;
  std::vector<double> values;  // x0, y0, x1, y1, ...
  std::vector<double> times;
  std::vector<std::size_t> lines;  // the line of each frame
  std::string line;
  std::size_t line_number = 0;
  std::size_t n_fields = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string_view text = io::trim(line);
    if (text.empty() || text.front() == '#') continue;
    const auto fields = io::split_fields(text);

    if (!header_done) {
      header_done = true;
      n_fields = fields.size();
      const bool numeric = std::all_of(fields.begin(), fields.end(), [](std::string_view f) {
        double ignored = 0.0;
        return io::parse_double(f, ignored);
      });
      if (!numeric) {
        for (auto field : fields) names.push_back(io::unquote(field));
        columns = find_xy(names);
        time_column = find_time(names);
        continue;
      }
      for (std::size_t c = 0; c < fields.size(); ++c) names.push_back(fmt::format("column {}", c + 1));
    }

    if (fields.size() != n_fields) {
      fail("{}:{}: {} fields, but the first line has {}: '{}'", file.string(), line_number, fields.size(), n_fields,
           text);
    }
    if (columns[0] < 0 || columns[1] < 0) {
      // No x and y: the last two columns that hold numbers on this first data line.
      std::vector<int> numeric;
      for (std::size_t c = 0; c < fields.size(); ++c) {
        double ignored = 0.0;
        if (io::parse_double(fields[c], ignored)) numeric.push_back(static_cast<int>(c));
      }
      if (numeric.size() < 2) {
        fail("{}:{}: no columns named x and y, and fewer than two numeric columns on the first data line: '{}'",
             file.string(), line_number, text);
      }
      columns = {numeric[numeric.size() - 2], numeric[numeric.size() - 1]};
    }
    for (int c : columns) {
      const std::string_view field = fields[static_cast<std::size_t>(c)];
      double value = 0.0;
      if (!io::parse_double(field, value) || !std::isfinite(value)) {
        fail("{}:{}: column {} ('{}'): '{}' is not a finite number", file.string(), line_number, c + 1,
             names[static_cast<std::size_t>(c)], field);
      }
      values.push_back(value);
    }
    if (time_column >= 0) {
      const std::string_view field = fields[static_cast<std::size_t>(time_column)];
      double t = 0.0;
      if (!io::parse_double(field, t) || !std::isfinite(t)) {
        fail("{}:{}: column {} ('{}'): '{}' is not a finite time", file.string(), line_number, time_column + 1,
             names[static_cast<std::size_t>(time_column)], field);
      }
      times.push_back(t);
    }
    lines.push_back(line_number);
  }
  if (in.bad()) fail("{}: reading the tip/tilt recording failed", file.string());
  if (values.empty()) fail("{}: the tip/tilt recording has no data lines", file.string());
  check_times(file, times, [&lines](std::size_t r) { return fmt::format("line {}", lines[r]); });
  const auto n = static_cast<Eigen::Index>(values.size() / 2);
  TiptiltRecording recording;
  recording.xy = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>(values.data(), n, 2);
  recording.t_s = Eigen::Map<const Eigen::VectorXd>(times.data(), static_cast<Eigen::Index>(times.size()));
  return recording;
}

TiptiltRecording read_fits_series(const fs::path& file) {
  const io::CsvTable table = io::read_fits(file);
  TiptiltRecording recording;
  Eigen::MatrixXd& series = recording.xy;
  if (table.image) {
    if (table.data.cols() == 2) {
      series = table.data;
    } else if (table.data.rows() == 2) {
      series = table.data.transpose();
    } else {
      fail("{}: the primary image is {} x {} (NAXIS2 x NAXIS1); a tip/tilt recording needs n x 2 or 2 x n",
           file.string(), table.data.rows(), table.data.cols());
    }
  } else {
    if (const int t = find_time(table.columns); t >= 0) {
      recording.t_s = table.data.col(t);
      const std::vector<double> times(recording.t_s.data(), recording.t_s.data() + recording.t_s.size());
      check_times(file, times, [](std::size_t r) { return fmt::format("table row {}", r + 1); });
    }
    const auto xy = find_xy(table.columns);
    if (xy[0] >= 0 && xy[1] >= 0) {
      series.resize(table.data.rows(), 2);
      series.col(0) = table.data.col(xy[0]);
      series.col(1) = table.data.col(xy[1]);
    } else if (table.data.cols() >= 2) {
      series = table.data.rightCols(2);
    } else {
      fail("{}: the table has no columns x and y and fewer than two numeric columns", file.string());
    }
  }
  if (series.rows() == 0) fail("{}: the tip/tilt recording is empty", file.string());
  for (Eigen::Index r = 0; r < series.rows(); ++r) {
    if (!series.row(r).allFinite()) {
      fail("{}: frame {} ({}, {}) is not finite", file.string(), r, series(r, 0), series(r, 1));
    }
  }
  return recording;
}

}  // namespace

TiptiltRecording read_tiptilt_recording(const fs::path& file) {
  if (!fs::is_regular_file(file)) fail("{}: the tip/tilt recording does not exist or is not a file", file.string());
  return is_fits(file) ? read_fits_series(file) : read_csv_series(file);
}

Eigen::MatrixXd read_tiptilt_series(const fs::path& file) { return read_tiptilt_recording(file).xy; }

Replay::Replay(const ReplayParams& params) : params_(params) {
  if (!std::isfinite(params.scale)) {
    fail("replay {}: the scale must be finite, got {}", params.file.string(), params.scale);
  }
  TiptiltRecording recording = read_tiptilt_recording(params.file);
  if (recording.xy.rows() < 2) {
    fail("{}: the tip/tilt recording has {} frame; a replay needs at least 2 (one frame is a constant offset{})",
         params.file.string(), recording.xy.rows(), params.remove_mean ? ", which remove_mean makes zero" : "");
  }
  data_ = recording.xy * params.scale;
  if (params.remove_mean) data_.rowwise() -= data_.colwise().mean();
  if (recording.t_s.size() >= 2) {
    interval_s_ = (recording.t_s(recording.t_s.size() - 1) - recording.t_s(0)) /
                  static_cast<double>(recording.t_s.size() - 1);
    check_no_dropped_frame(params.file, recording.t_s);
  }
}

void Replay::reset(Rng& rng, std::size_t /*n_frames*/, double rate_hz) {
  // A recording at another rate would play faster or slower than it was taken: refused before the first frame.
  if (interval_s_ > 0.0 && std::abs(interval_s_ * rate_hz - 1.0) > kRateTolerance) {
    fail("{}: recorded at {:.6g} Hz (mean t_s step {:.6g} s), but the loop runs at {:.6g} Hz; resample the recording "
         "to the loop rate, or set loop.rate_hz = {:.6g}",
         params_.file.string(), 1.0 / interval_s_, interval_s_, rate_hz, 1.0 / interval_s_);
  }
  const auto n = static_cast<std::size_t>(data_.rows());
  offset_ = 0;
  if (params_.random_start) {
    offset_ = std::min(n - 1, static_cast<std::size_t>(uniform(rng, 0.0, static_cast<double>(n))));
  }
}

void Replay::add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) {
  const auto row = static_cast<Eigen::Index>((offset_ + k) % static_cast<std::size_t>(data_.rows()));
  out(0) += data_(row, 0);
  out(1) += data_(row, 1);
}

std::string Replay::describe() const {
  return fmt::format("replay {} x {:g} ({} frames{}{})", params_.file.filename().string(), params_.scale,
                     data_.rows(), params_.remove_mean ? ", mean removed" : "",
                     params_.random_start ? ", random start" : "");
}

}  // namespace aorl::disturbance
