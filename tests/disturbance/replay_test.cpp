// Replay of recorded telemetry: the Keck recording from CSV, FITS round trips, column selection and error messages.

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <fitsio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "aorl/core/error.hpp"
#include "aorl/disturbance/sources.hpp"
#include "aorl/io/files.hpp"

namespace aorl::disturbance {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const fs::path kKeck = fs::path(AORL_REFERENCE_DIR) / "keck" / "keck_n0088_pol_1kHz.csv";
constexpr Eigen::Index kKeckRows = 35805;

class ReplayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / fmt::format("aorl_replay_{}_{}", ::getpid(), info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path file = dir_ / name;
    std::ofstream(file, std::ios::binary) << text;
    return file;
  }

  // A primary image of NAXIS1 = columns, NAXIS2 = rows holding `values` row by row.
  fs::path write_image(const std::string& name, long rows, long columns, const std::vector<double>& values) const {
    const fs::path file = dir_ / name;
    const std::string target = "!" + file.string();
    int status = 0;
    fitsfile* fits = nullptr;
    long size[2] = {columns, rows};
    fits_create_file(&fits, target.c_str(), &status);
    fits_create_img(fits, DOUBLE_IMG, 2, size, &status);
    fits_write_img(fits, TDOUBLE, 1, static_cast<LONGLONG>(values.size()), const_cast<double*>(values.data()),
                   &status);
    fits_close_file(fits, &status);
    EXPECT_EQ(status, 0);
    return file;
  }

  fs::path dir_;
};

bool bit_identical(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

TEST_F(ReplayTest, ReadsEveryRowOfTheKeckRecording) {
  const Eigen::MatrixXd series = read_tiptilt_series(kKeck);
  ASSERT_EQ(series.rows(), kKeckRows);
  ASSERT_EQ(series.cols(), 2);
  EXPECT_EQ(series(0, 0), -7.86122903e-02);
  EXPECT_EQ(series(0, 1), -5.97649999e-02);
  EXPECT_EQ(series(kKeckRows - 1, 0), -5.30164093e-02);
  EXPECT_EQ(series(kKeckRows - 1, 1), -7.15052858e-02);
  // The README's RMS about the mean: 0.094 (x), 0.086 (y) units.
  const Eigen::RowVector2d mean = series.colwise().mean();
  const Eigen::RowVector2d std = ((series.rowwise() - mean).colwise().squaredNorm() / kKeckRows).cwiseSqrt();
  EXPECT_NEAR(std(0), 0.094, 0.0005);
  EXPECT_NEAR(std(1), 0.086, 0.0005);
}

TEST_F(ReplayTest, ScaleMeanAndWrap) {
  const Eigen::MatrixXd raw = read_tiptilt_series(kKeck);
  Replay replay({.file = kKeck, .scale = 2.5, .remove_mean = false, .random_start = false});
  EXPECT_TRUE(bit_identical(replay.data(), raw * 2.5));
  Rng rng = RandomStreams(1).stream("disturbance");
  replay.reset(rng, 1000, 1000.0);
  EXPECT_EQ(replay.offset(), 0u);
  Eigen::VectorXd out(2);
  for (std::size_t k : {0u, 1u, 35804u, 35805u, 35806u, 3u * 35805u + 17u}) {
    out << 1.0, -1.0;
    replay.add_to(k, out);
    const auto row = static_cast<Eigen::Index>(k % kKeckRows);
    EXPECT_EQ(out(0), 1.0 + 2.5 * raw(row, 0)) << k;
    EXPECT_EQ(out(1), -1.0 + 2.5 * raw(row, 1)) << k;
  }

  Replay centred({.file = kKeck, .scale = 10.0, .remove_mean = true, .random_start = false});
  EXPECT_LT(centred.data().colwise().mean().cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::RowVector2d raw_mean = raw.colwise().mean();
  EXPECT_NEAR(centred.data()(5, 0), 10.0 * raw(5, 0) - 10.0 * raw_mean(0), 1e-12);
  EXPECT_THAT(centred.describe(), HasSubstr("keck_n0088_pol_1kHz.csv"));
}

TEST_F(ReplayTest, RandomStartIsUniformOverTheRecordingAndReproducible) {
  Replay replay({.file = kKeck, .scale = 1.0, .remove_mean = true, .random_start = true});
  const RandomStreams streams(12);
  double sum = 0.0;
  std::size_t distinct_from_zero = 0;
  const int n = 200;
  for (int i = 0; i < n; ++i) {
    Rng rng = streams.stream("disturbance", static_cast<std::uint64_t>(i));
    replay.reset(rng, 100, 1000.0);
    ASSERT_LT(replay.offset(), static_cast<std::size_t>(kKeckRows));
    sum += static_cast<double>(replay.offset());
    if (replay.offset() != 0) ++distinct_from_zero;
    Eigen::VectorXd out = Eigen::VectorXd::Zero(2);
    replay.add_to(10, out);
    const auto row = static_cast<Eigen::Index>((replay.offset() + 10) % kKeckRows);
    ASSERT_EQ(out(0), replay.data()(row, 0));
  }
  EXPECT_EQ(distinct_from_zero, static_cast<std::size_t>(n));
  EXPECT_NEAR(sum / n / kKeckRows, 0.5, 0.07);  // U[0, n): mean n/2, standard error 0.02 n
  Rng a = streams.stream("disturbance", 4);
  replay.reset(a, 100, 1000.0);
  const std::size_t first = replay.offset();
  Rng b = streams.stream("disturbance", 4);
  replay.reset(b, 100, 1000.0);
  EXPECT_EQ(replay.offset(), first);
}

TEST_F(ReplayTest, FitsTableRoundTripIsIdentical) {
  const io::CsvTable csv = io::read_csv(kKeck);
  const fs::path fits = dir_ / "keck.fits";
  io::write_fits_table(fits, csv.columns, csv.data);
  EXPECT_TRUE(bit_identical(read_tiptilt_series(fits), read_tiptilt_series(kKeck)));

  // Upper-case names in another order, and a gzip-compressed file.
  Eigen::MatrixXd swapped(csv.data.rows(), 3);
  swapped << csv.data.col(2), csv.data.col(1), csv.data.col(0);
  const fs::path upper = dir_ / "keck_upper.fits.gz";
  io::write_fits_table(upper, {"Y", "X", "TIME"}, swapped);
  EXPECT_TRUE(bit_identical(read_tiptilt_series(upper), read_tiptilt_series(kKeck)));

  Replay replay({.file = fits, .scale = 3.0, .remove_mean = false, .random_start = false});
  EXPECT_TRUE(bit_identical(replay.data(), read_tiptilt_series(kKeck) * 3.0));
}

TEST_F(ReplayTest, FitsImagesTwoByNAndNByTwo) {
  // Frames (x, y) = (k, -k / 2).
  const long n = 5;
  std::vector<double> rows_of_frames;  // n x 2: NAXIS1 = 2
  std::vector<double> rows_of_axes;    // 2 x n: NAXIS1 = n
  for (long k = 0; k < n; ++k) rows_of_frames.insert(rows_of_frames.end(), {double(k), -0.5 * k});
  for (long k = 0; k < n; ++k) rows_of_axes.push_back(double(k));
  for (long k = 0; k < n; ++k) rows_of_axes.push_back(-0.5 * k);
  Eigen::MatrixXd expected(n, 2);
  for (long k = 0; k < n; ++k) expected.row(k) << double(k), -0.5 * k;
  EXPECT_TRUE(bit_identical(read_tiptilt_series(write_image("n_by_2.fits", n, 2, rows_of_frames)), expected));
  EXPECT_TRUE(bit_identical(read_tiptilt_series(write_image("2_by_n.fit", 2, n, rows_of_axes)), expected));
  EXPECT_THROW(read_tiptilt_series(write_image("3_by_3.fits", 3, 3, std::vector<double>(9, 1.0))), Error);
}

TEST_F(ReplayTest, CsvColumnSelection) {
  // Without x and y: the last two numeric columns (a text column is allowed elsewhere).
  const fs::path named = write("named.csv", "# telemetry\ndate,tip,tilt,flag\n2017-01-01,1.5,2.5,ok\nday2,3,4,bad\n");
  Eigen::MatrixXd expected(2, 2);
  expected << 1.5, 2.5, 3, 4;
  EXPECT_TRUE(bit_identical(read_tiptilt_series(named), expected));

  const fs::path xy = write("xy.csv", "Y,t,X,other\n1,0,2,9\n3,1,4,9\n");
  expected << 2, 1, 4, 3;
  EXPECT_TRUE(bit_identical(read_tiptilt_series(xy), expected));

  const fs::path headerless = write("headerless.csv", "0,5,6\n1,7,8\n");
  expected << 5, 6, 7, 8;
  EXPECT_TRUE(bit_identical(read_tiptilt_series(headerless), expected));
}

TEST_F(ReplayTest, MalformedCsvNamesFileAndLine) {
  const fs::path bad = write("bad_telemetry.csv", "t_s,x,y\n0.000,1.0,2.0\n# comment\n0.001,1.0,oops\n");
  try {
    read_tiptilt_series(bad);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("bad_telemetry.csv:4"));
    EXPECT_THAT(e.what(), HasSubstr("'oops'"));
    EXPECT_THAT(e.what(), HasSubstr("'y'"));
  }
  const fs::path short_row = write("short_row.csv", "t_s,x,y\n0.000,1.0,2.0\n0.001,1.0\n");
  try {
    read_tiptilt_series(short_row);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("short_row.csv:3"));
  }
  const fs::path not_finite = write("not_finite.csv", "t_s,x,y\n0,inf,1\n");
  EXPECT_THROW(read_tiptilt_series(not_finite), Error);
  const fs::path empty = write("empty.csv", "t_s,x,y\n");
  EXPECT_THROW(read_tiptilt_series(empty), Error);
  try {
    Replay({.file = dir_ / "nowhere.csv", .scale = 1.0, .remove_mean = true, .random_start = true});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("nowhere.csv"));
  }
}

// The message of the aorl::Error that `f` throws ("" if none).
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST_F(ReplayTest, ARecordingAtAnotherRateIsRefusedAtTheReset) {
  // A 100 Hz recording played one sample per 1 kHz frame ran 10 times too fast without a word.
  std::string text = "t_s,x,y\n";
  for (int k = 0; k < 50; ++k) text += fmt::format("{:.2f},{},{}\n", 0.01 * k, std::sin(0.3 * k), std::cos(0.3 * k));
  Replay replay({.file = write("slow.csv", text), .scale = 1.0, .remove_mean = true, .random_start = false});
  RandomStreams streams(1);
  Rng rng = streams.stream("disturbance", 0);
  const std::string why = error_of([&] { replay.reset(rng, 100, 1000.0); });
  EXPECT_THAT(why, HasSubstr("slow.csv: recorded at 100 Hz"));
  EXPECT_THAT(why, HasSubstr("the loop runs at 1000 Hz"));
  // At its own rate it plays, sample k at frame k.
  replay.reset(rng, 100, 100.0);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(2);
  replay.add_to(3, out);
  EXPECT_DOUBLE_EQ(out(0), replay.data()(3, 0));
  // The Keck recording is at 1 kHz.
  Replay keck({.file = kKeck, .scale = 1.0, .remove_mean = true, .random_start = false});
  EXPECT_NO_THROW(keck.reset(rng, 100, 1000.0));
  EXPECT_THAT(error_of([&] { keck.reset(rng, 100, 500.0); }), HasSubstr("recorded at 1000 Hz"));
}

TEST_F(ReplayTest, TimesOutOfOrderOrDuplicatedAreErrorsNamingTheLine) {
  EXPECT_THAT(error_of([&] { read_tiptilt_series(write("order.csv", "t_s,x,y\n0.000,1,2\n0.002,1,2\n0.001,1,2\n")); }),
              HasSubstr("order.csv: line 4: time 0.001 s does not follow 0.002 s"));
  EXPECT_THAT(error_of([&] { read_tiptilt_series(write("dup.csv", "t_s,x,y\n0.000,1,2\n0.000,1,2\n0.001,1,2\n")); }),
              HasSubstr("dup.csv: line 3: time 0 s does not follow 0 s"));
  EXPECT_THAT(error_of([&] { read_tiptilt_series(write("text.csv", "t_s,x,y\n0.000,1,2\nnoon,1,2\n")); }),
              HasSubstr("text.csv:3: column 1 ('t_s'): 'noon' is not a finite time"));
  // The same checks on a FITS table's time column.
  Eigen::MatrixXd table(3, 3);
  table << 0.0, 1, 2, 0.002, 1, 2, 0.001, 1, 2;
  const fs::path fits = dir_ / "order.fits";
  io::write_fits_table(fits, {"t_s", "x", "y"}, table);
  EXPECT_THAT(error_of([&] { read_tiptilt_series(fits); }), HasSubstr("table row 3"));
}

// A regularly sampled recording with a step of two samples has lost a frame there (everything after it would play one
// frame early); a recording with irregular stamps (a bench's arrival times) is played as it is.
TEST_F(ReplayTest, ADroppedFrameInARegularRecordingIsRefused) {
  std::string regular = "t_s,x,y\n", jittered = "t_s,x,y\n";
  double t_jitter = 0.0;
  for (int k = 0; k < 200; ++k) {
    const double t = 0.001 * (k < 100 ? k : k + 1);  // frame 100 is missing
    regular += fmt::format("{:.6f},{},{}\n", t, 0.01 * k, -0.01 * k);
    t_jitter += 0.001 * (k % 4 == 0 ? 2.5 : 0.5);  // steps of 0.5 and 2.5 ms, mean 1 ms
    jittered += fmt::format("{:.6f},{},{}\n", t_jitter, 0.01 * k, -0.01 * k);
  }
  const fs::path gap = write("gap.csv", regular);
  EXPECT_THAT(error_of([&] { Replay({.file = gap, .scale = 1.0, .remove_mean = false, .random_start = false}); }),
              HasSubstr("gap.csv: frames 99 and 100 (t_s 0.099 and 0.101) are 2 steps apart"));
  const fs::path bench = write("bench.csv", jittered);
  Replay replay({.file = bench, .scale = 1.0, .remove_mean = false, .random_start = false});
  Eigen::VectorXd out = Eigen::VectorXd::Zero(2);
  replay.add_to(5, out);
  EXPECT_DOUBLE_EQ(out(0), 0.05);
  // The Keck recording (every step 1 ms) passes the check.
  EXPECT_NO_THROW(Replay({.file = kKeck, .scale = 1.0, .remove_mean = true, .random_start = false}));
}

TEST_F(ReplayTest, ASingleFrameIsNotAReplay) {
  // One row minus its mean was a zero disturbance.
  const fs::path one = write("one.csv", "t_s,x,y\n0.000,0.5,0.25\n");
  EXPECT_THAT(error_of([&] { Replay({.file = one, .scale = 1.0, .remove_mean = true, .random_start = true}); }),
              HasSubstr("one.csv: the tip/tilt recording has 1 frame"));
}

}  // namespace
}  // namespace aorl::disturbance
