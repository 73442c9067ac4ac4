// Tip/tilt imager: parity with hcipy v0.7.0 (tests/data/hcipy), analytic properties, and the fast path against the
// general matrix Fourier transform.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numbers>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Core>

#include "aorl/core/error.hpp"
#include "aorl/optics/mft.hpp"
#include "aorl/optics/tiptilt_imager.hpp"

// Counts heap allocations (Eigen and operator new both end in malloc) to check that the per-call path never allocates.
// (Not under AddressSanitizer, which owns malloc: the normal build checks it.)
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
extern "C" void* __libc_malloc(std::size_t size);
namespace {
std::atomic<bool> g_count_mallocs{false};
std::atomic<long> g_mallocs{0};
}  // namespace
extern "C" void* malloc(std::size_t size) {
  if (g_count_mallocs.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
#define AORL_COUNT_MALLOCS 1
#endif

namespace {

using aorl::optics::OpticsParams;
using aorl::optics::TipTiltImager;

const std::string kHcipyDir = std::string(AORL_REFERENCE_DIR) + "/hcipy";

// A comma-separated table: '#' lines are kept as comments, then either a header row or bare numeric rows.
struct Table {
  std::vector<std::string> comments;
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;

  int column(const std::string& name) const {
    const auto it = std::find(columns.begin(), columns.end(), name);
    if (it == columns.end()) throw std::runtime_error("no column " + name);
    return static_cast<int>(it - columns.begin());
  }
  double number(std::size_t row, const std::string& name) const { return std::stod(rows.at(row).at(column(name))); }
};

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(item);
  return out;
}

Table read_table(const std::string& path, bool has_header) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  Table t;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (line[0] == '#') {
      t.comments.push_back(line);
    } else if (has_header && t.columns.empty()) {
      t.columns = split(line, ',');
    } else {
      t.rows.push_back(split(line, ','));
    }
  }
  return t;
}

double rel_diff(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

OpticsParams params_for(int n, int q, double na) {
  OpticsParams p;
  p.pupil_samples = n;
  p.focal_q = q;
  p.focal_num_airy = na;
  return p;
}

// The general path: tilted complex pupil field through hcipy's Fraunhofer propagator (matrix Fourier transform).
Eigen::MatrixXd general_image(const OpticsParams& p, double ax, double ay) {
  using namespace aorl::optics;
  const double focal_length = 1.0;
  const Eigen::VectorXd x = pupil_axis(p.pupil_samples, p.diameter_m);
  const Eigen::MatrixXd aperture = circular_aperture(x, p.diameter_m);
  const double resolution = p.wavelength_m * focal_length / p.diameter_m;
  const Eigen::VectorXd u = focal_axis(p.focal_q, p.focal_num_airy, resolution);
  FraunhoferPropagator prop(x, p.diameter_m / p.pupil_samples, u, resolution / p.focal_q, p.wavelength_m, focal_length);
  Eigen::MatrixXcd field(x.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    for (Eigen::Index j = 0; j < x.size(); ++j) {
      const double phase = 2.0 * std::numbers::pi * (ax * x[i] + ay * x[j]) / p.diameter_m;
      field(j, i) = aperture(j, i) * std::polar(1.0, phase);
    }
  }
  Eigen::MatrixXd image;
  prop.power(field, image);
  return image;
}

using Config = std::tuple<int, int, int>;

// ---------------------------------------------------------------------------------------------------------------
// Parity with hcipy.

TEST(TipTiltImagerHcipy, CogVsTiltEveryRow) {
  const Table t = read_table(kHcipyDir + "/cog_vs_tilt.csv", true);
  ASSERT_EQ(t.rows.size(), 1215u);
  std::map<Config, std::vector<std::size_t>> by_config;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    by_config[{static_cast<int>(t.number(r, "N")), static_cast<int>(t.number(r, "q")),
               static_cast<int>(t.number(r, "num_airy"))}]
        .push_back(r);
  }
  ASSERT_EQ(by_config.size(), 27u);
  double max_cog_err = 0.0, max_power_err = 0.0, max_peak_err = 0.0;
  for (const auto& [config, rows] : by_config) {
    const auto [n, q, na] = config;
    ASSERT_EQ(rows.size(), 45u);
    TipTiltImager imager(params_for(n, q, na));
    EXPECT_EQ(imager.aperture_pixels(), static_cast<int>(t.number(rows[0], "n_pupil_px")));
    EXPECT_EQ(imager.focal_pixels(), static_cast<int>(t.number(rows[0], "focal_nx")));
    const double peak0 = t.number(rows[0], "peak0_pixel_power");
    EXPECT_LT(rel_diff(imager.image(0.0, 0.0).maxCoeff(), peak0), 1e-12);
    for (const std::size_t r : rows) {
      const double ax = t.number(r, "alpha_x"), ay = t.number(r, "alpha_y");
      const Eigen::Vector2d cog = imager.centre_of_gravity(ax, ay);
      const double err = std::max(std::abs(cog.x() - t.number(r, "cog_x")), std::abs(cog.y() - t.number(r, "cog_y")));
      EXPECT_LT(err, 1e-6) << "N=" << n << " q=" << q << " na=" << na << " a=(" << ax << ", " << ay << ")";
      max_cog_err = std::max(max_cog_err, err);
      const Eigen::MatrixXd& img = imager.image(ax, ay);
      const double power_err = rel_diff(img.sum() / imager.pupil_power(), t.number(r, "power_frac"));
      const double peak_err = rel_diff(img.maxCoeff() / peak0, t.number(r, "peak_pixel_rel"));
      EXPECT_LT(power_err, 1e-9);
      EXPECT_LT(peak_err, 1e-9);
      max_power_err = std::max(max_power_err, power_err);
      max_peak_err = std::max(max_peak_err, peak_err);
    }
  }
  std::cout << "max |COG - hcipy| = " << max_cog_err << " lambda/D, max rel power_frac error = " << max_power_err
            << ", max rel peak error = " << max_peak_err << "\n";
  RecordProperty("max_cog_error_lambda_d", std::to_string(max_cog_err));
}

TEST(TipTiltImagerHcipy, PsfImages) {
  const std::regex name_re(R"(psf_N(\d+)_q(\d+)_na(\d+)_ax([+-][0-9.]+)_ay([+-][0-9.]+)\.csv)");
  int files = 0;
  double worst_global = 0.0, worst_pixel = 0.0;
  for (const auto& entry : std::filesystem::directory_iterator(kHcipyDir)) {
    const std::string name = entry.path().filename().string();
    std::smatch m;
    if (!std::regex_match(name, m, name_re)) continue;
    ++files;
    const int n = std::stoi(m[1]), q = std::stoi(m[2]), na = std::stoi(m[3]);
    const double ax = std::stod(m[4]), ay = std::stod(m[5]);
    const Table t = read_table(entry.path().string(), false);
    TipTiltImager imager(params_for(n, q, na));
    const Eigen::MatrixXd& img = imager.image(ax, ay);
    const int nf = imager.focal_pixels();
    ASSERT_EQ(t.rows.size(), static_cast<std::size_t>(nf)) << name;

    // Header coordinates (printed with 6 significant digits) are the focal pixel centres.
    int coordinate_lines = 0;
    for (const std::string& c : t.comments) {
      for (const std::string tag : {"# x_lambda_over_D:", "# y_lambda_over_D:"}) {
        if (c.rfind(tag, 0) != 0) continue;
        ++coordinate_lines;
        std::stringstream ss(c.substr(tag.size()));
        std::vector<double> v;
        for (double d; ss >> d;) v.push_back(d);
        ASSERT_EQ(v.size(), static_cast<std::size_t>(nf)) << name;
        for (int k = 0; k < nf; ++k) {
          EXPECT_NEAR(imager.focal_coordinates()[k], v[k], 5e-6 * std::max(1.0, std::abs(v[k]))) << name << " " << k;
        }
      }
    }
    EXPECT_EQ(coordinate_lines, 2) << name;

    Eigen::MatrixXd ref(nf, nf);
    for (int r = 0; r < nf; ++r) {
      ASSERT_EQ(t.rows[r].size(), static_cast<std::size_t>(nf)) << name;
      for (int c = 0; c < nf; ++c) ref(r, c) = std::stod(t.rows[r][c]);
    }
    const double peak = ref.maxCoeff();
    const double global = (img - ref).cwiseAbs().maxCoeff() / peak;
    double pixel = 0.0;
    for (int r = 0; r < nf; ++r) {
      for (int c = 0; c < nf; ++c) {
        if (ref(r, c) > 1e-6 * peak) pixel = std::max(pixel, rel_diff(img(r, c), ref(r, c)));
      }
    }
    EXPECT_LT(global, 1e-9) << name;
    EXPECT_LT(pixel, 1e-9) << name;
    worst_global = std::max(worst_global, global);
    worst_pixel = std::max(worst_pixel, pixel);
  }
  EXPECT_EQ(files, 3);
  std::cout << "PSF max |ours - hcipy| / peak = " << worst_global << ", max per-pixel relative error (> 1e-6 peak) = "
            << worst_pixel << "\n";
}

TEST(TipTiltImagerHcipy, SummaryReproduced) {
  const Table cogs = read_table(kHcipyDir + "/cog_vs_tilt.csv", true);
  const Table summary = read_table(kHcipyDir + "/summary.csv", true);
  ASSERT_EQ(summary.rows.size(), 27u);
  // summary.csv is printed with 6 significant digits.
  const auto near6 = [](double ours, double ref) { return std::abs(ours - ref) <= 6e-6 * std::abs(ref) + 1e-12; };
  for (std::size_t s = 0; s < summary.rows.size(); ++s) {
    const int n = static_cast<int>(summary.number(s, "N")), q = static_cast<int>(summary.number(s, "q"));
    const int na = static_cast<int>(summary.number(s, "num_airy"));
    TipTiltImager imager(params_for(n, q, na));
    std::vector<double> alphas;
    for (std::size_t r = 0; r < cogs.rows.size(); ++r) {
      if (cogs.number(r, "N") == n && cogs.number(r, "q") == q && cogs.number(r, "num_airy") == na &&
          cogs.number(r, "alpha_y") == 0.0) {
        alphas.push_back(cogs.number(r, "alpha_x"));
      }
    }
    ASSERT_EQ(alphas.size(), 41u);
    double bias = std::nan(""), cog_max = -1e300, alpha_at_max = std::nan(""), cog_na1 = std::nan("");
    double max_within5 = -1e300;
    std::vector<double> la, lc;
    for (const double a : alphas) {
      const double c = imager.centre_of_gravity(a, 0.0).x();
      if (a == 0.0) bias = c;
      if (a != 0.0 && std::abs(a) <= na / 2.0) {
        la.push_back(a);
        lc.push_back(c);
      }
      if (a >= 0.0 && c > cog_max) {
        cog_max = c;
        alpha_at_max = a;
      }
      if (a == na + 1.0) cog_na1 = c;
      if (a > 0.0 && std::abs(c / a - 1.0) <= 0.05) max_within5 = std::max(max_within5, a);
    }
    // Least-squares line through the linear range (numpy.polyfit degree 1).
    const double k = static_cast<double>(la.size());
    double sa = 0, sc = 0, saa = 0, sac = 0;
    for (std::size_t i = 0; i < la.size(); ++i) {
      sa += la[i];
      sc += lc[i];
      saa += la[i] * la[i];
      sac += la[i] * lc[i];
    }
    const double slope = (k * sac - sa * sc) / (k * saa - sa * sa);
    const double intercept = (sc - slope * sa) / k;
    double resid = 0.0;
    for (std::size_t i = 0; i < la.size(); ++i) resid = std::max(resid, std::abs(lc[i] - (slope * la[i] + intercept)));

    const std::string where = "N=" + std::to_string(n) + " q=" + std::to_string(q) + " na=" + std::to_string(na);
    EXPECT_TRUE(near6(bias, summary.number(s, "bias_lambda_over_D"))) << where << " bias " << bias;
    EXPECT_TRUE(near6(slope, summary.number(s, "gain_fit_0_to_na_over_2"))) << where << " gain " << slope;
    EXPECT_TRUE(near6(intercept, summary.number(s, "intercept"))) << where << " intercept " << intercept;
    EXPECT_TRUE(near6(resid, summary.number(s, "max_resid_linear_fit"))) << where << " resid " << resid;
    EXPECT_EQ(max_within5, summary.number(s, "max_alpha_with_ratio_within_5pct")) << where;
    EXPECT_EQ(alpha_at_max, summary.number(s, "alpha_at_cog_max")) << where;
    EXPECT_TRUE(near6(cog_max, summary.number(s, "cog_max"))) << where << " cog_max " << cog_max;
    EXPECT_TRUE(near6(cog_na1, summary.number(s, "cog_at_alpha_na_plus_1"))) << where << " cog(na+1) " << cog_na1;
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Analytic properties.

TEST(TipTiltImagerAnalytic, EnergyConservedOverOnePeriod) {
  // A focal field of N lambda/D (num_airy = N/2) is one period of the sampled pupil's spectrum, sampled at or above
  // Nyquist, so the image sums exactly to the pupil power (Parseval) for any tilt and q.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> tilt(-20.0, 20.0);
  for (const auto& [n, q, na] : std::vector<std::tuple<int, int, double>>{
           {32, 1, 16.0}, {32, 2, 16.0}, {33, 3, 16.5}, {64, 2, 32.0}, {20, 4, 10.0}}) {
    TipTiltImager imager(params_for(n, q, na));
    const double d = 1.0 / n;
    EXPECT_DOUBLE_EQ(imager.pupil_power(), imager.aperture_pixels() * d * d);
    for (int i = 0; i < 5; ++i) {
      const double ax = i == 0 ? 0.0 : tilt(rng), ay = i == 0 ? 0.0 : tilt(rng);
      EXPECT_NEAR(imager.image(ax, ay).sum() / imager.pupil_power(), 1.0, 1e-12) << n << " " << q << " " << ax;
    }
  }
  // A finite field of view approaches it from below.
  const double na8 = TipTiltImager(params_for(64, 2, 8)).image(0, 0).sum();
  const double na16 = TipTiltImager(params_for(64, 2, 16)).image(0, 0).sum();
  const double pupil = TipTiltImager(params_for(64, 2, 8)).pupil_power();
  EXPECT_LT(na8, na16);
  EXPECT_LT(na16, pupil);
  EXPECT_GT(na16 / pupil, 0.985);
}

TEST(TipTiltImagerAnalytic, PeakOfUntiltedImage) {
  const Table t = read_table(kHcipyDir + "/cog_vs_tilt.csv", true);
  for (const auto& [n, q, na] : std::vector<Config>{{64, 2, 8}, {128, 3, 12}, {256, 4, 16}}) {
    OpticsParams p = params_for(n, q, na);
    TipTiltImager imager(p);
    const Eigen::MatrixXd& img = imager.image(0.0, 0.0);
    const int centre = imager.focal_pixels() / 2;
    ASSERT_EQ(imager.focal_coordinates()[centre], 0.0);
    // On axis every pupil pixel adds in phase: |E|^2 = (n_px (D/N)^2 / (lambda f))^2, times the pixel area.
    const double d = p.diameter_m / n;
    const double pixel_m = p.wavelength_m * 1.0 / (p.diameter_m * q);
    const double expected =
        std::pow(imager.aperture_pixels() * d * d / (p.wavelength_m * 1.0), 2) * pixel_m * pixel_m;
    EXPECT_NEAR(img(centre, centre) / expected, 1.0, 1e-13);
    EXPECT_EQ(img.maxCoeff(), img(centre, centre));
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      if (t.number(r, "N") == n && t.number(r, "q") == q && t.number(r, "num_airy") == na) {
        EXPECT_NEAR(expected / t.number(r, "peak0_pixel_power"), 1.0, 1e-13);
        EXPECT_NEAR(expected / (pixel_m * pixel_m) / t.number(r, "peak0_intensity"), 1.0, 1e-12);
        break;
      }
    }
  }
}

TEST(TipTiltImagerAnalytic, AiryFirstZero) {
  // The first dark ring of a filled circular aperture is at 1.2197 lambda/D.
  TipTiltImager imager(params_for(256, 50, 2));
  const Eigen::MatrixXd& img = imager.image(0.0, 0.0);
  const Eigen::VectorXd& u = imager.focal_coordinates();
  const int centre = imager.focal_pixels() / 2;
  int k = centre + 1;
  while (k + 1 < imager.focal_pixels() && img(centre, k + 1) < img(centre, k)) ++k;
  EXPECT_NEAR(u[k], 1.2197, 0.02);
  EXPECT_LT(img(centre, k) / img(centre, centre), 1e-4);
}

TEST(TipTiltImagerAnalytic, CogFollowsTiltWithDocumentedGain) {
  // docs/optics.md: gain 0.987 / 0.991 / 0.993 for num_airy 8 / 12 / 16 and a bias of about -0.001 to -0.0024.
  for (const auto& [na, gain] : std::vector<std::pair<double, double>>{{8, 0.987}, {12, 0.991}, {16, 0.993}}) {
    TipTiltImager imager(params_for(64, 2, na));
    const Eigen::Vector2d cog = imager.centre_of_gravity(1.3, 0.0);
    EXPECT_NEAR(cog.x(), gain * 1.3, 0.006) << na;
    EXPECT_NEAR(cog.y(), 0.0, 0.003) << na;
    const Eigen::Vector2d diag = imager.centre_of_gravity(-1.3, 1.3);
    EXPECT_NEAR(diag.x(), -gain * 1.3, 0.006) << na;
    EXPECT_NEAR(diag.y(), gain * 1.3, 0.006) << na;
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Fast path against the general matrix Fourier transform of the complex tilted field.

TEST(TipTiltImagerMft, FastPathEqualsGeneralTransform) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> tilt(-12.0, 12.0);
  double worst = 0.0;
  for (const auto& [n, q, na] : std::vector<std::tuple<int, int, double>>{
           {64, 2, 8}, {64, 4, 16}, {128, 3, 12}, {33, 3, 5.5}, {17, 1, 4.5}, {2, 2, 2}, {48, 2, 30}, {256, 2, 4}}) {
    const OpticsParams p = params_for(n, q, na);
    TipTiltImager imager(p);
    for (int i = 0; i < 4; ++i) {
      const double ax = i == 0 ? 0.0 : tilt(rng), ay = i == 0 ? 0.0 : tilt(rng);
      const Eigen::MatrixXd general = general_image(p, ax, ay);
      const Eigen::MatrixXd& fast = imager.image(ax, ay);
      ASSERT_EQ(fast.rows(), general.rows());
      const double err = (fast - general).cwiseAbs().maxCoeff() / general.maxCoeff();
      EXPECT_LT(err, 1e-12) << "N=" << n << " q=" << q << " na=" << na << " a=(" << ax << ", " << ay << ")";
      worst = std::max(worst, err);
    }
  }
  std::cout << "fast path vs general MFT: max |diff| / peak = " << worst << "\n";
}

TEST(TipTiltImagerMft, CogFromMarginalsEqualsCogOfImage) {
  // centre_of_gravity() may skip the image (Gram route); both routes give sum(I u) / sum(I).
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> tilt(-10.0, 10.0);
  for (const auto& [n, q, na] : std::vector<std::tuple<int, int, double>>{
           {64, 2, 8}, {64, 4, 16}, {128, 4, 16}, {256, 4, 16}, {33, 3, 16.5}, {16, 8, 8}}) {
    TipTiltImager imager(params_for(n, q, na));
    const Eigen::VectorXd& u = imager.focal_coordinates();
    for (int i = 0; i < 5; ++i) {
      const double ax = tilt(rng), ay = tilt(rng);
      const Eigen::Vector2d cog = imager.centre_of_gravity(ax, ay);
      const Eigen::MatrixXd& img = imager.image(ax, ay);
      const double total = img.sum();
      EXPECT_NEAR(cog.x(), img.colwise().sum().dot(u.transpose()) / total, 1e-13) << n << " " << q << " " << na;
      EXPECT_NEAR(cog.y(), img.rowwise().sum().dot(u) / total, 1e-13) << n << " " << q << " " << na;
    }
  }
}

TEST(TipTiltImagerMft, ForwardAndBackwardMatchDirectSums) {
  using aorl::optics::MatrixFourierTransform;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(5, -1.0, 1.0), y = Eigen::VectorXd::LinSpaced(4, -0.7, 0.8);
  const Eigen::VectorXd u = Eigen::VectorXd::LinSpaced(6, -3.0, 2.5), v = Eigen::VectorXd::LinSpaced(3, -2.0, 1.0);
  const double wi = 0.37, wo = 1.9;
  MatrixFourierTransform mft(x, y, u, v, wi, wo);
  Eigen::MatrixXcd in(4, 5), out_f(3, 6);
  for (Eigen::Index i = 0; i < in.size(); ++i) in(i) = {g(rng), g(rng)};
  for (Eigen::Index i = 0; i < out_f.size(); ++i) out_f(i) = {g(rng), g(rng)};
  Eigen::MatrixXcd fwd, bwd;
  mft.forward(in, fwd);
  mft.backward(out_f, bwd);
  ASSERT_EQ(fwd.rows(), 3);
  ASSERT_EQ(fwd.cols(), 6);
  ASSERT_EQ(bwd.rows(), 4);
  ASSERT_EQ(bwd.cols(), 5);
  const std::complex<double> i1(0.0, 1.0);
  for (int l = 0; l < 3; ++l) {
    for (int k = 0; k < 6; ++k) {
      std::complex<double> s = 0;
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 5; ++i) s += in(j, i) * std::exp(-i1 * (u[k] * x[i] + v[l] * y[j]));
      }
      EXPECT_LT(std::abs(fwd(l, k) - wi * s), 1e-13);
    }
  }
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 5; ++i) {
      std::complex<double> s = 0;
      for (int l = 0; l < 3; ++l) {
        for (int k = 0; k < 6; ++k) s += out_f(l, k) * std::exp(i1 * (u[k] * x[i] + v[l] * y[j]));
      }
      EXPECT_LT(std::abs(bwd(j, i) - wo / (4.0 * std::numbers::pi * std::numbers::pi) * s), 1e-13);
    }
  }
  Eigen::MatrixXcd wrong(5, 4);
  EXPECT_THROW(mft.forward(wrong, fwd), aorl::Error);
}

// ---------------------------------------------------------------------------------------------------------------
// Grid, errors, allocation.

TEST(TipTiltImager, FocalGridMatchesHcipyConvention) {
  TipTiltImager a(params_for(64, 2, 8));
  ASSERT_EQ(a.focal_pixels(), 32);
  EXPECT_DOUBLE_EQ(a.focal_coordinates()[0], -8.0);
  EXPECT_DOUBLE_EQ(a.focal_coordinates()[31], 7.5);
  EXPECT_EQ(a.focal_coordinates()[16], 0.0);
  TipTiltImager odd(params_for(16, 3, 1.5));  // n = 9, centred on 0
  ASSERT_EQ(odd.focal_pixels(), 9);
  EXPECT_NEAR(odd.focal_coordinates()[0], -4.0 / 3.0, 1e-15);
  EXPECT_NEAR(odd.focal_coordinates()[4], 0.0, 1e-15);
  EXPECT_NEAR(odd.focal_coordinates()[8], 4.0 / 3.0, 1e-15);
  // int(2 q num_airy) truncates.
  EXPECT_EQ(TipTiltImager(params_for(16, 3, 1.4)).focal_pixels(), 8);
  // The staircase of a disc has about 0.6 N/2 steps.
  TipTiltImager big(params_for(256, 4, 16));
  EXPECT_GT(big.staircase_steps(), 60);
  EXPECT_LT(big.staircase_steps(), 90);
}

TEST(TipTiltImager, RejectsBadParameters) {
  const auto message = [](const OpticsParams& p) {
    try {
      TipTiltImager imager(p);
    } catch (const aorl::Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  OpticsParams p = params_for(1, 2, 8);
  EXPECT_NE(message(p).find("pupil_samples"), std::string::npos);
  EXPECT_NE(message(p).find("1"), std::string::npos);
  p = params_for(64, 0, 8);
  EXPECT_NE(message(p).find("focal_q must be >= 1, got 0"), std::string::npos);
  p = params_for(64, 2, 0);
  EXPECT_NE(message(p).find("focal_num_airy must be > 0, got 0"), std::string::npos);
  p = params_for(64, 2, -3);
  EXPECT_NE(message(p).find("focal_num_airy must be > 0, got -3"), std::string::npos);
  p = params_for(64, 1, 0.2);
  EXPECT_NE(message(p).find("0.4"), std::string::npos);
  p = params_for(64, 2, 8);
  p.diameter_m = -1;
  EXPECT_NE(message(p).find("diameter_m must be > 0, got -1"), std::string::npos);
  p = params_for(64, 2, 8);
  p.wavelength_m = 0;
  EXPECT_NE(message(p).find("wavelength_m must be > 0, got 0"), std::string::npos);
}

TEST(TipTiltImager, PerCallPathDoesNotAllocate) {
#if defined(AORL_COUNT_MALLOCS)
  // Both COG routes: image marginals (64,2,8), (128,3,12), (256,4,16), (256,4,32) and Gram (64,4,16), (128,4,32).
  for (const auto& [n, q, na] :
       std::vector<Config>{{64, 2, 8}, {128, 3, 12}, {256, 4, 16}, {256, 4, 32}, {64, 4, 16}, {128, 4, 32}}) {
    TipTiltImager imager(params_for(n, q, na));
    imager.centre_of_gravity(0.1, 0.2);
    g_mallocs = 0;
    g_count_mallocs = true;
    double sink = 0.0;
    for (int i = 0; i < 3; ++i) {
      sink += imager.image(0.3 * i, -1.1).sum();
      sink += imager.centre_of_gravity(2.5, 0.7 * i).x();
    }
    g_count_mallocs = false;
    EXPECT_EQ(g_mallocs.load(), 0) << "N=" << n << " q=" << q << " na=" << na;
    EXPECT_TRUE(std::isfinite(sink));
  }
  // The counter itself works.
  g_mallocs = 0;
  g_count_mallocs = true;
  Eigen::VectorXd* v = new Eigen::VectorXd(1000);
  g_count_mallocs = false;
  EXPECT_GE(g_mallocs.load(), 2);
  delete v;
#else
  GTEST_SKIP() << "malloc counting needs glibc";
#endif
}

}  // namespace
