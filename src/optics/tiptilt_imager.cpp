#include "aorl/optics/tiptilt_imager.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "aorl/core/error.hpp"
#include "aorl/optics/mft.hpp"

namespace aorl::optics {

namespace {

// Tiles of the final product keep Eigen's packing buffers (at most 64 x 128 doubles each) on the stack, so image()
// never reaches the heap whatever the grid size.
constexpr Eigen::Index kTileRows = 64;
constexpr Eigen::Index kTileCols = 64;
constexpr Eigen::Index kTileDepth = 128;

// dst = lhs * rhs, tile by tile.
template <typename Lhs, typename Rhs>
void tiled_product(const Lhs& lhs, const Rhs& rhs, Eigen::MatrixXd& dst) {
  const Eigen::Index rows = lhs.rows(), cols = rhs.cols(), depth = lhs.cols();
  for (Eigen::Index c0 = 0; c0 < cols; c0 += kTileCols) {
    const Eigen::Index cb = std::min(kTileCols, cols - c0);
    for (Eigen::Index r0 = 0; r0 < rows; r0 += kTileRows) {
      const Eigen::Index rb = std::min(kTileRows, rows - r0);
      auto tile = dst.block(r0, c0, rb, cb);
      for (Eigen::Index k0 = 0; k0 < depth; k0 += kTileDepth) {
        const Eigen::Index kb = std::min(kTileDepth, depth - k0);
        if (k0 == 0) {
          tile.noalias() = lhs.block(r0, k0, rb, kb) * rhs.block(k0, c0, kb, cb);
        } else {
          tile.noalias() += lhs.block(r0, k0, rb, kb) * rhs.block(k0, c0, kb, cb);
        }
      }
    }
  }
}

}  // namespace

struct TipTiltImager::Impl {
  int half = 0;                // Pupil pixels with x >= 0 along an axis.
  int aperture_pixels = 0;
  double pupil_power = 0.0;    // W for 1 W/m^2.
  double scale = 0.0;          // (D/N)^4 / (D q)^2: |folded sum|^2 -> power per focal pixel.
  Eigen::VectorXd u;           // Focal pixel centres, lambda/D.
  Eigen::VectorXd g;           // 2 pi x_m / D for the pupil pixels x_m >= 0, rad per lambda/D.
  Eigen::MatrixXd cos_table;   // w_m cos(g_m u_k), focal pixels x half; w_m = 2 off-centre, 1 on a centre pixel.
  Eigen::MatrixXd sin_table;   // w_m sin(g_m u_k).
  // Staircase of the quarter aperture: rows j < row_end[t] contain at least the columns [col_begin[t], col_end[t]).
  std::vector<int> row_end;
  std::vector<int> col_begin;
  std::vector<int> col_end;
  // Work buffers.
  Eigen::VectorXd cos_x, sin_x, cos_y, sin_y;  // cos(g_m a), sin(g_m a) per axis.
  Eigen::MatrixXd rows_factor;                 // Prefix sums over y of the y cosines, focal pixels x K.
  Eigen::MatrixXd cols_factor;                 // Segment sums over x of the x cosines, focal pixels x K.
  Eigen::VectorXd accumulator;
  Eigen::MatrixXd image;
  Eigen::VectorXd column_sums;
  Eigen::VectorXd row_sums;
  // The COG needs only the marginals sum_l G(l, k)^2 = b_k^T (A^T A) b_k of G = A B^T; through the K x K Gram
  // matrices this costs about 4 n K^2 instead of n^2 K, the cheaper route when K is small next to n.
  bool cog_through_gram = false;
  Eigen::MatrixXd gram_rows, gram_cols;  // A^T A, B^T B.
  Eigen::MatrixXd work_rows, work_cols;  // A B^T B, B A^T A.

  void compute_factors(double tilt_x, double tilt_y);
  void compute_image();
};

void TipTiltImager::ImplDeleter::operator()(Impl* impl) const { delete impl; }

TipTiltImager::TipTiltImager(const OpticsParams& params) : params_(params), impl_(new Impl) {
  if (!(params.diameter_m > 0.0)) aorl::fail("optics diameter_m must be > 0, got {}", params.diameter_m);
  if (!(params.wavelength_m > 0.0)) aorl::fail("optics wavelength_m must be > 0, got {}", params.wavelength_m);
  if (params.pupil_samples < 2) aorl::fail("optics pupil_samples must be >= 2, got {}", params.pupil_samples);
  if (params.focal_q < 1) aorl::fail("optics focal_q must be >= 1, got {}", params.focal_q);
  if (!(params.focal_num_airy > 0.0)) aorl::fail("optics focal_num_airy must be > 0, got {}", params.focal_num_airy);

  Impl& s = *impl_;
  const int big_n = params.pupil_samples;
  const double diameter = params.diameter_m;
  const double delta = diameter / big_n;
  s.u = focal_axis(params.focal_q, params.focal_num_airy);
  const int n = static_cast<int>(s.u.size());

  const Eigen::VectorXd x = pupil_axis(big_n, diameter);
  const Eigen::MatrixXd aperture = circular_aperture(x, diameter);
  s.aperture_pixels = static_cast<int>(aperture.sum());
  s.pupil_power = s.aperture_pixels * delta * delta;
  s.scale = std::pow(delta, 4) / std::pow(diameter * params.focal_q, 2);

  // Fold onto x, y >= 0: pixel i0 + m mirrors pixel N - 1 - (i0 + m); for odd N, m = 0 is the centre (x = 0).
  const int i0 = big_n / 2;
  s.half = big_n - i0;
  s.g.resize(s.half);
  Eigen::VectorXd weight(s.half);
  for (int m = 0; m < s.half; ++m) {
    const int i = i0 + m;
    s.g[m] = std::numbers::pi * (2 * i - big_n + 1) / big_n;
    weight[m] = (2 * i - big_n + 1 == 0) ? 1.0 : 2.0;
  }
  s.cos_table.resize(n, s.half);
  s.sin_table.resize(n, s.half);
  for (int m = 0; m < s.half; ++m) {
    for (int k = 0; k < n; ++k) {
      s.cos_table(k, m) = weight[m] * std::cos(s.g[m] * s.u[k]);
      s.sin_table(k, m) = weight[m] * std::sin(s.g[m] * s.u[k]);
    }
  }

  // Row lengths of the quarter aperture; a disc gives contiguous rows starting at x = 0, non-increasing in y.
  std::vector<int> length(s.half, 0);
  for (int j = 0; j < s.half; ++j) {
    while (length[j] < s.half && aperture(i0 + j, i0 + length[j]) > 0.5) ++length[j];
    for (int m = length[j]; m < s.half; ++m) {
      if (aperture(i0 + j, i0 + m) > 0.5) aorl::fail("aperture row {} is not contiguous", i0 + j);
    }
    if (j > 0 && length[j] > length[j - 1]) aorl::fail("aperture row {} is wider than the row below", i0 + j);
  }
  for (int j = 0; j < s.half && length[j] > 0; ++j) {
    if (j + 1 == s.half || length[j + 1] != length[j]) {
      s.row_end.push_back(j + 1);
      s.col_end.push_back(length[j]);
    }
  }
  const int steps = static_cast<int>(s.row_end.size());
  if (steps == 0) aorl::fail("the aperture has no pixel on a {} x {} pupil grid", big_n, big_n);
  s.col_begin.resize(steps);
  for (int t = 0; t < steps; ++t) s.col_begin[t] = t + 1 < steps ? s.col_end[t + 1] : 0;

  s.cos_x.resize(s.half);
  s.sin_x.resize(s.half);
  s.cos_y.resize(s.half);
  s.sin_y.resize(s.half);
  s.rows_factor.resize(n, steps);
  s.cols_factor.resize(n, steps);
  s.accumulator.resize(n);
  s.image.resize(n, n);
  s.column_sums.resize(n);
  s.row_sums.resize(n);
  const double image_cost = static_cast<double>(n) * n * steps + 3.0 * n * n;
  const double gram_cost = 4.0 * n * steps * steps + 4.0 * n * steps;
  s.cog_through_gram = gram_cost < image_cost;
  if (s.cog_through_gram) {
    s.gram_rows.resize(steps, steps);
    s.gram_cols.resize(steps, steps);
    s.work_rows.resize(n, steps);
    s.work_cols.resize(n, steps);
  }
}

int TipTiltImager::focal_pixels() const { return static_cast<int>(impl_->u.size()); }

const Eigen::VectorXd& TipTiltImager::focal_coordinates() const { return impl_->u; }

int TipTiltImager::aperture_pixels() const { return impl_->aperture_pixels; }

double TipTiltImager::pupil_power() const { return impl_->pupil_power; }

int TipTiltImager::staircase_steps() const { return static_cast<int>(impl_->row_end.size()); }

void TipTiltImager::Impl::compute_factors(double tilt_x, double tilt_y) {
  // cos(g (u - a)) = cos(g u) cos(g a) + sin(g u) sin(g a): only 2 x half sines and cosines per call.
  for (int m = 0; m < half; ++m) {
    cos_x[m] = std::cos(g[m] * tilt_x);
    sin_x[m] = std::sin(g[m] * tilt_x);
    cos_y[m] = std::cos(g[m] * tilt_y);
    sin_y[m] = std::sin(g[m] * tilt_y);
  }
  const int steps = static_cast<int>(row_end.size());
  // Sum over the staircase: S(v, u) = sum_t [sum_{y rows < row_end[t]} Cy] [sum_{x in [col_begin[t], col_end[t])} Cx].
  for (int t = 0; t < steps; ++t) {
    auto col = cols_factor.col(t);
    col.setZero();
    for (int m = col_begin[t]; m < col_end[t]; ++m) col += cos_table.col(m) * cos_x[m] + sin_table.col(m) * sin_x[m];
  }
  accumulator.setZero();
  for (int t = 0, j = 0; t < steps; ++t) {
    for (; j < row_end[t]; ++j) accumulator += cos_table.col(j) * cos_y[j] + sin_table.col(j) * sin_y[j];
    rows_factor.col(t) = accumulator;
  }
}

void TipTiltImager::Impl::compute_image() {
  tiled_product(rows_factor, cols_factor.transpose(), image);
  image = image.array().square() * scale;
}

const Eigen::MatrixXd& TipTiltImager::image(double tilt_x_lambda_d, double tilt_y_lambda_d) {
  impl_->compute_factors(tilt_x_lambda_d, tilt_y_lambda_d);
  impl_->compute_image();
  return impl_->image;
}

Eigen::Vector2d TipTiltImager::centre_of_gravity(double tilt_x_lambda_d, double tilt_y_lambda_d) {
  Impl& s = *impl_;
  s.compute_factors(tilt_x_lambda_d, tilt_y_lambda_d);
  if (s.cog_through_gram) {
    // Marginals of the unscaled image; the scale cancels in the ratio.
    tiled_product(s.rows_factor.transpose(), s.rows_factor, s.gram_rows);
    tiled_product(s.cols_factor.transpose(), s.cols_factor, s.gram_cols);
    tiled_product(s.cols_factor, s.gram_rows, s.work_cols);
    tiled_product(s.rows_factor, s.gram_cols, s.work_rows);
    s.column_sums.noalias() = (s.work_cols.array() * s.cols_factor.array()).rowwise().sum().matrix();
    s.row_sums.noalias() = (s.work_rows.array() * s.rows_factor.array()).rowwise().sum().matrix();
  } else {
    s.compute_image();
    s.column_sums.noalias() = s.image.colwise().sum().transpose();
    s.row_sums.noalias() = s.image.rowwise().sum();
  }
  const double total = s.column_sums.sum();
  return {s.column_sums.dot(s.u) / total, s.row_sums.dot(s.u) / total};
}

}  // namespace aorl::optics
