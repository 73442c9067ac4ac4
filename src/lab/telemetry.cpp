#include "aorl/lab/telemetry.hpp"

#include <fitsio.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include <fmt/format.h>

#include "aorl/core/error.hpp"

namespace aorl::lab {
namespace {

struct FitsCloser {
  void operator()(fitsfile* f) const {
    int status = 0;
    if (f) fits_close_file(f, &status);
  }
};

void check(int status, const std::filesystem::path& file, const char* what) {
  if (status == 0) return;
  char text[FLEN_STATUS] = {0};
  fits_get_errstatus(status, text);
  fail("{}: cannot {}: {} (cfitsio status {})", file.string(), what, text, status);
}

const std::vector<std::string>& units() {
  static const std::vector<std::string> u{"",         "s",        "s",        "",         "lambda/D", "lambda/D",
                                          "rad RMS",  "rad RMS",  "rad RMS",  "rad RMS",  "",         "lambda/D",
                                          "lambda/D", "lambda/D", "lambda/D", "lambda/D", "lambda/D", "s",
                                          "",         "frames"};
  return u;
}

}  // namespace

const std::vector<std::string>& telemetry_column_names() {
  static const std::vector<std::string> names{
      "frame", "t_s", "t_unix_s", "cnt0", "obs_x", "obs_y", "cmd_x", "cmd_y", "dm_x", "dm_y", "reward", "x", "y",
      "true_dist_x", "true_dist_y", "true_res_x", "true_res_y", "latency_s", "stall", "missed"};
  static_assert(kTelemetryColumns == 20);
  return names;
}

EpisodeRecorder::EpisodeRecorder(std::size_t capacity)
    : data_(static_cast<Eigen::Index>(capacity), static_cast<Eigen::Index>(kTelemetryColumns)) {
  data_.setConstant(std::numeric_limits<double>::quiet_NaN());
}

void EpisodeRecorder::begin() {
  data_.topRows(static_cast<Eigen::Index>(rows_)).setConstant(std::numeric_limits<double>::quiet_NaN());
  rows_ = 0;
}

double* EpisodeRecorder::row(std::size_t t) {
  if (t >= static_cast<std::size_t>(data_.rows())) return nullptr;
  rows_ = std::max(rows_, t + 1);
  return data_.row(static_cast<Eigen::Index>(t)).data();
}

std::filesystem::path episode_file(const std::filesystem::path& dir, std::uint64_t index) {
  return dir / fmt::format("episode_{:06d}.fits", index);
}

std::uint64_t last_episode_index(const std::filesystem::path& dir) {
  std::uint64_t last = 0;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    // episode_ + 6 or more digits + .fits
    constexpr std::size_t kPrefix = 8, kSuffix = 5;
    if (name.size() < kPrefix + 6 + kSuffix || name.rfind("episode_", 0) != 0 ||
        name.compare(name.size() - kSuffix, kSuffix, ".fits") != 0) {
      continue;
    }
    const std::string digits = name.substr(kPrefix, name.size() - kPrefix - kSuffix);
    if (digits.find_first_not_of("0123456789") != std::string::npos) continue;
    last = std::max<std::uint64_t>(last, std::stoull(digits));
  }
  return last;
}

void EpisodeRecorder::write(const std::filesystem::path& file, const TelemetryHeader& header) const {
  std::error_code ec;
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path(), ec);
  int status = 0;
  fitsfile* raw = nullptr;
  std::string name = "!";  // "!": replace an existing file
  name += file.string();
  fits_create_file(&raw, name.c_str(), &status);
  check(status, file, "create the FITS file");
  std::unique_ptr<fitsfile, FitsCloser> fits(raw);

  // One binary table of doubles, with units.
  const auto& names = telemetry_column_names();
  std::vector<std::string> forms(names.size(), "1D");
  std::vector<char*> ttype, tform, tunit;
  std::vector<std::string> unit_copy = units();
  for (std::size_t c = 0; c < names.size(); ++c) {
    ttype.push_back(const_cast<char*>(names[c].c_str()));
    tform.push_back(forms[c].data());
    tunit.push_back(unit_copy[c].data());
  }
  char extname[] = "TELEMETRY";
  const auto n = static_cast<LONGLONG>(rows_);
  fits_create_tbl(fits.get(), BINARY_TBL, n, static_cast<int>(names.size()), ttype.data(), tform.data(), tunit.data(),
                  extname, &status);
  check(status, file, "create the telemetry table");

  // Header: what the episode was.
  auto key_text = [&](const char* key, const std::string& value, const char* comment) {
    fits_update_key_str(fits.get(), const_cast<char*>(key), const_cast<char*>(value.c_str()),
                        const_cast<char*>(comment), &status);
  };
  auto key_double = [&](const char* key, double value, const char* comment) {
    fits_update_key_dbl(fits.get(), const_cast<char*>(key), value, 15, const_cast<char*>(comment), &status);
  };
  auto key_long = [&](const char* key, long long value, const char* comment) {
    fits_update_key_lng(fits.get(), const_cast<char*>(key), value, const_cast<char*>(comment), &status);
  };
  key_text("ORIGIN", "aorl", "bench telemetry");
  key_text("SCENARIO", header.scenario, "scenario name");
  key_text("PREFIX", header.prefix, "bench stream prefix");
  key_long("EPISODE", static_cast<long long>(header.episode), "episode index");
  key_text("SEED", std::to_string(header.seed), "episode seed");
  key_double("RATE_HZ", header.rate_hz, "loop rate, Hz");
  key_long("LAG", header.lag_frames, "nominal lag used for x, y (pseudo open loop), frames");
  key_double("RWDSCALE", header.reward_scale, "reward scale b, lambda/D");
  key_double("CMDSCALE", header.command_lambda_d_per_unit, "PSF shift per command-stream unit, lambda/D");
  key_long("TRUTH", header.truth ? 1 : 0, "1 if the bench published its true disturbance");
  key_long("COMPLETE", header.complete ? 1 : 0, "1 if the episode ran to its end");
  check(status, file, "write the header keywords");

  std::vector<double> column(rows_);
  for (int c = 0; c < kTelemetryColumns && rows_ > 0; ++c) {
    for (std::size_t r = 0; r < rows_; ++r) column[r] = data_(static_cast<Eigen::Index>(r), c);
    fits_write_col(fits.get(), TDOUBLE, c + 1, 1, 1, n, column.data(), &status);
    check(status, file, "write a column");
  }
  raw = fits.release();
  fits_close_file(raw, &status);
  check(status, file, "close the FITS file");
}

}  // namespace aorl::lab
