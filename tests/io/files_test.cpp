// Round trips of the result writers (JSON, CSV, FITS bit-exact) and their error messages.

#include "aorl/io/files.hpp"

#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <fitsio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"

namespace aorl::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A fresh directory per test, removed afterwards.
class WritersTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / fmt::format("aorl_writers_{}_{}", ::getpid(), info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// Values that stress a text round trip: tiny, huge, subnormal, negative zero, infinities, random mantissas.
Eigen::MatrixXd awkward_values() {
  Rng rng = RandomStreams(11).stream("writers");
  Eigen::MatrixXd data(40, 3);
  for (Eigen::Index r = 0; r < data.rows(); ++r) {
    for (Eigen::Index c = 0; c < data.cols(); ++c) {
      data(r, c) = standard_normal(rng) * std::pow(10.0, uniform(rng, -300.0, 300.0));
    }
  }
  data(0, 0) = -0.0;
  data(1, 0) = std::numeric_limits<double>::denorm_min();
  data(2, 0) = std::numeric_limits<double>::max();
  data(3, 0) = -std::numeric_limits<double>::infinity();
  data(4, 0) = 0.1;
  data(5, 0) = 1.0 / 3.0;
  data(6, 0) = std::numeric_limits<double>::lowest();
  data(7, 0) = std::numeric_limits<double>::min();
  return data;
}

bool bit_identical(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index r = 0; r < a.rows(); ++r) {
    for (Eigen::Index c = 0; c < a.cols(); ++c) {
      const double x = a(r, c);
      const double y = b(r, c);
      if (std::memcmp(&x, &y, sizeof x) != 0) return false;
    }
  }
  return true;
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}

TEST_F(WritersTest, JsonRoundTripAtomic) {
  const nlohmann::json value = {{"rms", 0.1234567890123456789}, {"name", "integrator"}, {"gains", {0.1, 0.2}}};
  const fs::path file = dir_ / "sub" / "summary.json";
  write_json(file, value);
  EXPECT_EQ(read_json(file), value);
  write_json(file, {{"replaced", true}});
  EXPECT_EQ(read_json(file), nlohmann::json({{"replaced", true}}));
  // Only the target is left behind (no temporary).
  int entries = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir_ / "sub")) ++entries;
  EXPECT_EQ(entries, 1);
}

// The contents of a file.
std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST_F(WritersTest, CsvAndFitsWritesKilledMidwayLeaveThePreviousFile) {
  // CSV and FITS were written in place: a run killed mid-write left telemetry.csv cut mid-line.
  const Eigen::MatrixXd big = Eigen::MatrixXd::Random(2000000, 4);
  for (const std::string name : {"telemetry.csv", "telemetry.fits"}) {
    const fs::path file = dir_ / name;
    write_text(file, "previous run\n");
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      if (name.ends_with(".csv")) {
        write_csv(file, {"a", "b", "c", "d"}, big);
      } else {
        for (int k = 0; k < 100; ++k) write_fits_table(file, {"a", "b", "c", "d"}, big);
      }
      ::_exit(0);
    }
    ::usleep(150000);
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << name << ": the write finished before the kill; the test needs a larger table";
    EXPECT_EQ(read_text(file), "previous run\n") << name;
  }
  // A finished write replaces the file and leaves no temporary.
  const fs::path file = dir_ / "small.csv";
  write_csv(file, {"a"}, Eigen::MatrixXd::Ones(3, 1));
  write_fits_table(dir_ / "small.fits.gz", {"a"}, Eigen::MatrixXd::Ones(3, 1));
  EXPECT_EQ(read_text(file), "a\n1\n1\n1\n");
  EXPECT_EQ(read_fits(dir_ / "small.fits.gz").data.rows(), 3);
  for (const auto& entry : fs::directory_iterator(dir_)) {
    const std::string n = entry.path().filename().string();
    if (n.rfind(".tmp", 0) == 0) {
      EXPECT_EQ(n.find(std::to_string(::getpid())), std::string::npos) << n;
    }
  }
}

TEST_F(WritersTest, AFitsHeaderDeclaringMoreDataThanTheFileHoldsIsAnError) {
  // A primary image header of 999999999 x 2 doubles and no data: read_fits allocated 16 GB (std::bad_alloc).
  std::string header;
  for (const char* card : {"SIMPLE  =                    T", "BITPIX  =                  -64",
                           "NAXIS   =                    2", "NAXIS1  =                    2",
                           "NAXIS2  =            999999999", "END"}) {
    header += std::string(card) + std::string(80 - std::strlen(card), ' ');
  }
  header.resize(2880, ' ');
  const fs::path file = dir_ / "huge.fits";
  write_text(file, header);
  try {
    read_fits(file);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(file.string() + ": the header declares a primary image of 1999999998 values"));
  }
  // A real table still reads.
  write_fits_table(dir_ / "ok.fits", {"a", "b"}, Eigen::MatrixXd::Ones(4, 2));
  EXPECT_EQ(read_fits(dir_ / "ok.fits").data.rows(), 4);
}

TEST_F(WritersTest, JsonErrorsNameTheFile) {
  const fs::path bad = dir_ / "broken.json";
  write_text(bad, "{\"a\": 1,,}");
  try {
    read_json(bad);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("broken.json"));
  }
  try {
    read_json(dir_ / "missing.json");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing.json"));
  }
}

TEST_F(WritersTest, CsvRoundTripBitExact) {
  const Eigen::MatrixXd data = awkward_values();
  const fs::path file = dir_ / "table.csv";
  write_csv(file, {"t_s", "x", "y"}, data);
  const CsvTable table = read_csv(file);
  EXPECT_EQ(table.columns, (std::vector<std::string>{"t_s", "x", "y"}));
  EXPECT_EQ(table.column("y"), 2);
  EXPECT_EQ(table.column("z"), -1);
  EXPECT_FALSE(table.image);
  EXPECT_TRUE(bit_identical(table.data, data));
  std::ifstream in(file);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "t_s,x,y");
}

TEST_F(WritersTest, CsvReadsCommentsBlankLinesAndCrlf) {
  const fs::path file = dir_ / "commented.csv";
  write_text(file, "# a comment\r\n a , b \r\n1,+2\r\n\r\n# another\r\n-3.5e-3 , nan\r\n");
  const CsvTable table = read_csv(file);
  EXPECT_EQ(table.columns, (std::vector<std::string>{"a", "b"}));
  ASSERT_EQ(table.data.rows(), 2);
  EXPECT_EQ(table.data(0, 1), 2.0);
  EXPECT_EQ(table.data(1, 0), -3.5e-3);
  EXPECT_TRUE(std::isnan(table.data(1, 1)));
}

TEST_F(WritersTest, CsvErrorsNameFileLineAndColumn) {
  const fs::path file = dir_ / "malformed.csv";
  write_text(file, "t_s,x,y\n0,1,2\n# skipped\n0.001,1.5x,3\n");
  try {
    read_csv(file);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("malformed.csv:4"));
    EXPECT_THAT(e.what(), HasSubstr("column 2"));
    EXPECT_THAT(e.what(), HasSubstr("'1.5x'"));
  }
  write_text(file, "t_s,x,y\n0,1\n");
  try {
    read_csv(file);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("malformed.csv:2"));
  }
  EXPECT_THROW(write_csv(file, {"only_one"}, Eigen::MatrixXd::Zero(2, 2)), Error);
  EXPECT_THROW(read_csv(dir_ / "missing.csv"), Error);
}

TEST_F(WritersTest, FitsTableRoundTripBitExact) {
  const Eigen::MatrixXd data = awkward_values();
  const fs::path file = dir_ / "table.fits";
  write_fits_table(file, {"t_s", "x", "y"}, data);
  write_fits_table(file, {"t_s", "x", "y"}, data);  // replaces the existing file
  const CsvTable table = read_fits(file);
  EXPECT_EQ(table.columns, (std::vector<std::string>{"t_s", "x", "y"}));
  EXPECT_FALSE(table.image);
  EXPECT_TRUE(bit_identical(table.data, data));

  // A strided view (a block of a larger matrix) is written the same.
  Eigen::MatrixXd wide = Eigen::MatrixXd::Random(40, 5);
  wide.block(0, 1, 40, 3) = data;
  write_fits_table(file, {"a", "b", "c"}, wide.block(0, 1, 40, 3));
  EXPECT_TRUE(bit_identical(read_fits(file).data, data));
}

TEST_F(WritersTest, FitsPrimaryImageIsRowsByColumns) {
  const fs::path file = dir_ / "image.fits";
  const std::string name = "!" + file.string();
  int status = 0;
  fitsfile* fits = nullptr;
  long size[2] = {3, 2};  // NAXIS1 = 3 columns, NAXIS2 = 2 rows
  const double pixels[6] = {1, 2, 3, 4, 5, 6};
  fits_create_file(&fits, name.c_str(), &status);
  fits_create_img(fits, DOUBLE_IMG, 2, size, &status);
  fits_write_img(fits, TDOUBLE, 1, 6, const_cast<double*>(pixels), &status);
  fits_close_file(fits, &status);
  ASSERT_EQ(status, 0);

  const CsvTable table = read_fits(file);
  EXPECT_TRUE(table.image);
  ASSERT_EQ(table.data.rows(), 2);
  ASSERT_EQ(table.data.cols(), 3);
  EXPECT_EQ(table.data(0, 2), 3.0);
  EXPECT_EQ(table.data(1, 0), 4.0);
  EXPECT_EQ(table.columns.size(), 3u);
}

TEST_F(WritersTest, FitsImageRoundTripBitExactWithItsUnit) {
  Eigen::MatrixXd image = awkward_values().leftCols(3).topRows(5);  // 5 rows (y) x 3 columns (x)
  image(4, 2) = std::numeric_limits<double>::quiet_NaN();           // off the pupil
  const fs::path file = dir_ / "image.fits";
  write_fits_image(file, image, "nm");
  const CsvTable table = read_fits(file);
  EXPECT_TRUE(table.image);
  EXPECT_TRUE(bit_identical(table.data, image));

  int status = 0;
  fitsfile* fits = nullptr;
  char unit[FLEN_VALUE] = "";
  fits_open_file(&fits, file.c_str(), READONLY, &status);
  fits_read_key(fits, TSTRING, "BUNIT", unit, nullptr, &status);
  fits_close_file(fits, &status);
  ASSERT_EQ(status, 0);
  EXPECT_STREQ(unit, "nm");
}

TEST_F(WritersTest, FitsErrorsNameTheFile) {
  const fs::path file = dir_ / "not_fits.fits";
  write_text(file, "plain text, not FITS\n");
  try {
    read_fits(file);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("not_fits.fits"));
  }
  EXPECT_THROW(write_fits_table(file, {"a"}, Eigen::MatrixXd::Zero(3, 2)), Error);
}

}  // namespace
}  // namespace aorl::io
