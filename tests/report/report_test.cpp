#include "aorl/report/report.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "aorl/core/error.hpp"

namespace aorl::report {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// Width and height from a PNG's IHDR chunk (big-endian at bytes 16..23).
std::pair<int, int> png_size(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::vector<unsigned char> head(24);
  in.read(reinterpret_cast<char*>(head.data()), 24);
  auto be = [&](int o) { return (head[o] << 24) | (head[o + 1] << 16) | (head[o + 2] << 8) | head[o + 3]; };
  if (head[1] != 'P' || head[2] != 'N' || head[3] != 'G') return {0, 0};
  return {be(16), be(20)};
}

void write(const fs::path& file, const std::string& text) { std::ofstream(file) << text; }

fs::path make_run() {
  const fs::path dir = fs::temp_directory_path() / "aorl_report_test";
  fs::remove_all(dir);
  fs::create_directories(dir / "evaluate");
  std::ostringstream log;
  log << "episode,iterations,collector,rms_lambda_d,eval_rms_lambda_d\n";
  for (int k = 0; k < 40; ++k) {
    log << k << "," << 500 * (k + 1) << ",policy," << 2.0 * std::exp(-0.1 * k) + 0.05 << ","
        << (k % 10 == 9 ? 0.1 : -1.0) << "\n";
  }
  write(dir / "train_log.csv", log.str());
  write(dir / "summary.json", R"({"integrator_rms": 0.38, "scenario": "vibrations", "seed": 1})");
  for (const char* name : {"open_loop", "integrator", "rl"}) {
    std::ostringstream psd, tel;
    psd << "frequency_hz,psd_x,psd_y\n";
    for (int i = 0; i <= 512; ++i) psd << i * 1000.0 / 1024 << "," << 1.0 / (1 + i) << "," << 2.0 / (1 + i) << "\n";
    tel << "t_s,res_x,res_y\n";
    for (int k = 0; k < 1000; ++k) tel << k / 1000.0 << "," << std::sin(0.08 * k) << ",0\n";
    write(dir / "evaluate" / (std::string("psd_") + name + ".csv"), psd.str());
    write(dir / "evaluate" / (std::string("telemetry_") + name + ".csv"), tel.str());
  }
  write(dir / "evaluate" / "summary.json", R"({"rms_rl": 0.05, "rms_integrator": 0.38, "ratio": 7.6})");
  write(dir / "rms_vs_frequency.csv", "frequency_hz,rms_rl,rms_integrator\n0.2,0.1,0.2\n1.0,0.15,0.6\n1.6,0.2,1.1\n");
  return dir;
}

TEST(Report, RendersEveryFigureWithContent) {
  const fs::path dir = make_run();
  const Report r = render(dir);
  std::map<std::string, const Figure*> by_name;
  for (const Figure& f : r.figures) by_name[f.file.filename().string()] = &f;
  ASSERT_TRUE(by_name.count("training_curve.png"));
  ASSERT_TRUE(by_name.count("psd.png"));
  ASSERT_TRUE(by_name.count("timeseries.png"));
  ASSERT_TRUE(by_name.count("rms_vs_frequency.png"));

  EXPECT_EQ(by_name["training_curve.png"]->points, 40u);
  EXPECT_EQ(by_name["training_curve.png"]->series.size(), 3u);  // training, evaluation, integrator line
  EXPECT_EQ(by_name["psd.png"]->points, 3u * 512u);
  EXPECT_EQ(by_name["psd.png"]->series,
            (std::vector<std::string>{"open loop", "optimal integrator", "learned policy"}));
  EXPECT_EQ(by_name["timeseries.png"]->points, 3u * 501u);
  EXPECT_EQ(by_name["rms_vs_frequency.png"]->points, 6u);
  for (const Figure& f : r.figures) {
    EXPECT_EQ(png_size(f.file), std::make_pair(1000, 620)) << f.file;
    EXPECT_GT(fs::file_size(f.file), 15000u) << f.file;  // an empty frame with axes is ~10 kB
  }

  std::ifstream in(r.index);
  std::stringstream html;
  html << in.rdbuf();
  EXPECT_THAT(html.str(), HasSubstr("figures/training_curve.png"));
  EXPECT_THAT(html.str(), HasSubstr("evaluate/figures/psd.png"));
  EXPECT_THAT(html.str(), HasSubstr("<td>ratio</td><td>7.6</td>"));
  EXPECT_THAT(html.str(), HasSubstr("<td>scenario</td><td>vibrations</td>"));
}

TEST(Report, MissingFolderIsAnError) {
  EXPECT_THROW(render("/nonexistent/aorl/run"), Error);
}

TEST(Report, ATelemetryWithoutRowsIsAnErrorNamingTheFile) {
  // A header alone (a run stopped before its first frame) failed as "is gnuplot installed?".
  const fs::path dir = fs::temp_directory_path() / "aorl_report_test_empty";
  fs::remove_all(dir);
  fs::create_directories(dir);
  write(dir / "telemetry.csv", "t_s,dist_x,dist_y,res_x,res_y\n");
  try {
    render(dir);
    FAIL() << "a zero-row telemetry rendered";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr((dir / "telemetry.csv").string() + ": no data rows"));
    EXPECT_THAT(e.what(), ::testing::Not(HasSubstr("gnuplot")));
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace aorl::report
