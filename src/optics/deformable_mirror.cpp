#include "aorl/optics/deformable_mirror.hpp"

#include <cmath>
#include <vector>

#include "aorl/core/error.hpp"
#include "aorl/optics/mft.hpp"

namespace aorl::optics {

DeformableMirror::DeformableMirror(const DeformableMirrorParams& params, int samples, double diameter_m)
    : params_(params), samples_(samples) {
  const int k = params.actuators_across;
  if (k < 1) fail("dm: key 'dm.actuators_across' = {} must be at least 1", k);
  if (!(params.pitch_m > 0.0)) fail("dm: actuator pitch {} m must be positive", params.pitch_m);
  if (!(params.crosstalk > 0.0 && params.crosstalk < 1.0)) {
    fail("dm: key 'dm.crosstalk' = {} must be in (0, 1)", params.crosstalk);
  }
  if (!(params.cutoff > 0.0)) fail("dm: influence cut-off {} pitches must be positive", params.cutoff);
  sigma_m_ = params.pitch_m / std::sqrt(-2.0 * std::log(params.crosstalk));
  actuator_axis_.resize(k);
  for (int i = 0; i < k; ++i) actuator_axis_[i] = (i - 0.5 * (k - 1)) * params.pitch_m;

  const Eigen::VectorXd x = pupil_axis(samples, diameter_m);
  const double s2 = 2.0 * sigma_m_ * sigma_m_;
  const double reach = params.cutoff * params.pitch_m;
  const double offset = std::exp(-reach * reach / s2);
  std::vector<Eigen::Triplet<double>> entries;
  for (int ay = 0; ay < k; ++ay) {
    for (int ax = 0; ax < k; ++ax) {
      for (int iy = 0; iy < samples; ++iy) {
        const double dy = x[iy] - actuator_axis_[ay];
        if (std::abs(dy) > reach) continue;
        for (int ix = 0; ix < samples; ++ix) {
          const double dx = x[ix] - actuator_axis_[ax];
          const double r2 = dx * dx + dy * dy;
          if (r2 > reach * reach) continue;
          entries.emplace_back(iy * samples + ix, ay * k + ax, std::exp(-r2 / s2) - offset);
        }
      }
    }
  }
  influence_.resize(static_cast<Eigen::Index>(samples) * samples, static_cast<Eigen::Index>(k) * k);
  influence_.setFromTriplets(entries.begin(), entries.end());

  gx_.resize(samples, k);
  for (int i = 0; i < samples; ++i) {
    for (int j = 0; j < k; ++j) gx_(i, j) = std::exp(-(x[i] - actuator_axis_[j]) * (x[i] - actuator_axis_[j]) / s2);
  }
  work_.resize(k, samples);
}

void DeformableMirror::surface_exact(const Eigen::Ref<const Eigen::VectorXd>& commands_m,
                                     Eigen::Ref<Eigen::VectorXd> out) const {
  out.noalias() = influence_ * commands_m;
}

void DeformableMirror::surface(const Eigen::Ref<const Eigen::VectorXd>& commands_m, Eigen::Ref<Eigen::VectorXd> out) {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const int k = params_.actuators_across, n = samples_;
  const Eigen::Map<const RowMajor> a(commands_m.data(), k, k);  // a(iy, ix)
  Eigen::Map<RowMajor> s(out.data(), n, n);                       // s(iy, ix)
  work_.noalias() = a * gx_.transpose();                          // k x N: sum over actuator columns
  s.noalias() = gx_ * work_;                                      // N x N: sum over actuator rows
}

}  // namespace aorl::optics
