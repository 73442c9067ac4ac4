#include "aorl/control/modal.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/SVD>

#include "aorl/core/error.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::control {

Eigen::MatrixXd slaving_matrix(const Eigen::MatrixXd& interaction, int actuators_across, double fraction) {
  const int k = actuators_across;
  if (k < 1 || interaction.cols() != static_cast<Eigen::Index>(k) * k) {
    fail("slaving: the interaction matrix has {} columns, not {} x {} actuators", interaction.cols(), k, k);
  }
  if (!(fraction >= 0.0 && fraction < 1.0)) fail("slaving: fraction {} must be in [0, 1)", fraction);
  const Eigen::VectorXd seen = interaction.colwise().norm();
  const double floor = fraction * seen.maxCoeff();
  std::vector<Eigen::Index> column(static_cast<std::size_t>(seen.size()), -1);
  Eigen::Index controlled = 0;
  for (Eigen::Index j = 0; j < seen.size(); ++j) {
    if (seen[j] >= floor) column[static_cast<std::size_t>(j)] = controlled++;
  }
  Eigen::MatrixXd slaving = Eigen::MatrixXd::Zero(seen.size(), controlled);
  for (int iy = 0; iy < k; ++iy) {
    for (int ix = 0; ix < k; ++ix) {
      const Eigen::Index j = iy * k + ix;
      if (column[static_cast<std::size_t>(j)] >= 0) {
        slaving(j, column[static_cast<std::size_t>(j)]) = 1.0;
        continue;
      }
      std::vector<Eigen::Index> masters;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int y = iy + dy, x = ix + dx;
          if ((dx == 0 && dy == 0) || y < 0 || y >= k || x < 0 || x >= k) continue;
          const Eigen::Index c = column[static_cast<std::size_t>(y * k + x)];
          if (c >= 0) masters.push_back(c);
        }
      }
      for (const Eigen::Index c : masters) slaving(j, c) = 1.0 / static_cast<double>(masters.size());
    }
  }
  return slaving;
}

ModalBasis::ModalBasis(const Eigen::MatrixXd& interaction, double threshold, const Eigen::MatrixXd& slaving) {
  if (interaction.size() == 0) fail("modal basis: the interaction matrix is empty");
  if (!(threshold >= 0.0 && threshold < 1.0)) fail("modal basis: threshold {} must be in [0, 1)", threshold);
  if (slaving.size() > 0 && slaving.rows() != interaction.cols()) {
    fail("modal basis: the slaving matrix has {} rows for {} actuators", slaving.rows(), interaction.cols());
  }
  // Q: an orthonormal basis of the mirror shapes the slaving allows (all of them without slaving).
  Eigen::MatrixXd q;
  if (slaving.size() > 0) {
    const Eigen::JacobiSVD<Eigen::MatrixXd> shapes(slaving, Eigen::ComputeThinU);
    const Eigen::VectorXd& s = shapes.singularValues();
    Eigen::Index rank = 0;
    while (rank < s.size() && s[rank] > 1e-9 * s[0]) ++rank;
    q = shapes.matrixU().leftCols(rank);
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(slaving.size() > 0 ? Eigen::MatrixXd(interaction * q) : interaction,
                                              Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  Eigen::Index kept = 0;
  while (kept < s.size() && s[kept] > threshold * s[0] && s[kept] > 0.0) ++kept;
  singular_values_ = s.head(kept);
  reconstructor_ = singular_values_.cwiseInverse().asDiagonal() * svd.matrixU().leftCols(kept).transpose();
  v_ = slaving.size() > 0 ? Eigen::MatrixXd(q * svd.matrixV().leftCols(kept)) : svd.matrixV().leftCols(kept);
}

void ModalBasis::coefficients(const Eigen::Ref<const Eigen::VectorXd>& slopes, Eigen::Ref<Eigen::VectorXd> c) const {
  c.noalias() = reconstructor_ * slopes;
}

void ModalBasis::commands(const Eigen::Ref<const Eigen::VectorXd>& c, Eigen::Ref<Eigen::VectorXd> a) const {
  a.noalias() = v_ * c;
}

void ModalBasis::project(const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> c) const {
  c.noalias() = v_.transpose() * a;
}

ModalIntegrator::ModalIntegrator(ModalBasis basis, const Eigen::VectorXd& gains, double leak)
    : basis_(std::move(basis)),
      uniform_(gains.size() == 1),
      leak_(leak),
      c_(basis_.modes()),
      integrated_(Eigen::VectorXd::Zero(basis_.actuators())) {
  if (!(leak >= 0.0 && leak < 1.0)) fail("modal integrator: leak {} must be in [0, 1)", leak);
  if (gains.size() == 1) {
    gains_ = Eigen::VectorXd::Constant(basis_.modes(), gains[0]);
  } else if (gains.size() == basis_.modes()) {
    gains_ = gains;
  } else {
    fail("modal integrator: {} gains for {} modes (give one, or one per mode)", gains.size(), basis_.modes());
  }
  leaks_ = Eigen::VectorXd::Constant(basis_.modes(), leak);
}

ModalIntegrator::ModalIntegrator(ModalBasis basis, const Eigen::VectorXd& gains, const Eigen::VectorXd& leaks)
    : ModalIntegrator(std::move(basis), gains, 0.0) {
  if (leaks.size() != basis_.modes()) {
    fail("modal integrator: {} leaks for {} modes (give one per mode)", leaks.size(), basis_.modes());
  }
  for (Eigen::Index m = 0; m < leaks.size(); ++m) {
    if (!(leaks[m] >= 0.0 && leaks[m] < 1.0)) fail("modal integrator: leak {} of mode {} must be in [0, 1)", leaks[m], m);
  }
  leaks_ = leaks;
  leak_ = leaks.maxCoeff();
  modal_leak_ = true;
  leaked_.resize(basis_.modes());
  held_.resize(basis_.actuators());
}

void ModalIntegrator::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                          const Eigen::Ref<const Eigen::VectorXd>& previous, Eigen::Ref<Eigen::VectorXd> action) {
  integrated_ += previous;
  basis_.coefficients(observation, c_);
  c_.array() *= gains_.array();
  basis_.commands(c_, action);
  if (!modal_leak_) {
    if (leak_ > 0.0) action -= leak_ * integrated_;
    return;
  }
  // Per-mode leaks: u = V V^T u + (u - V V^T u), the first bled off mode by mode, the rest at the largest leak.
  basis_.project(integrated_, leaked_);
  basis_.commands(leaked_, held_);
  action -= leak_ * (integrated_ - held_);
  leaked_.array() *= leaks_.array();
  basis_.commands(leaked_, held_);
  action -= held_;
}

Eigen::MatrixXd record_pseudo_open_loop(loop::Environment& env, Controller& controller, const ModalBasis& basis,
                                        std::uint64_t seed, std::size_t frames) {
  const auto modes = static_cast<Eigen::Index>(basis.modes());
  Eigen::MatrixXd pol(static_cast<Eigen::Index>(frames), modes);
  Eigen::VectorXd c(modes), position(modes), previous = Eigen::VectorXd::Zero(env.action_size()),
                  action(env.action_size());
  env.reset(seed);
  controller.reset();
  for (std::size_t k = 0; k < frames; ++k) {
    const loop::Step& now = env.current();
    basis.coefficients(now.observation, c);
    basis.project(now.correction, position);
    pol.row(static_cast<Eigen::Index>(k)) = (c + position).transpose();
    controller.act(now.observation, previous, action);
    const loop::Step& next = env.step(action);
    previous = next.applied;
    if (next.done && k + 1 < frames) {
      env.reset(seed + k + 1);
      controller.reset();
      previous.setZero();
    }
  }
  return pol;
}

namespace {

// Mean square residual of the integrator with gain g and lag tau on the series p.
double integrator_residual(const Eigen::Ref<const Eigen::VectorXd>& p, int tau, double g,
                           std::vector<double>& commands) {
  const auto n = p.size();
  commands.assign(static_cast<std::size_t>(tau), 0.0);
  double position = 0.0, sum = 0.0;
  for (Eigen::Index t = 0; t < n; ++t) {
    // DM_t = DM_{t-1} + a_{t-tau}; r_t = p_t - DM_t; a_t = g r_t.
    if (t >= tau) position += commands[static_cast<std::size_t>(t % tau)];
    const double r = p[t] - position;
    sum += r * r;
    commands[static_cast<std::size_t>(t % tau)] = g * r;
  }
  return sum / static_cast<double>(n);
}

}  // namespace

Eigen::VectorXd optimal_modal_gains(const Eigen::MatrixXd& pol, int lag_frames, double max_gain) {
  if (lag_frames < 1) fail("optimal_modal_gains: lag {} frames must be at least 1", lag_frames);
  Eigen::VectorXd gains(pol.cols());
  std::vector<double> commands;
  for (Eigen::Index m = 0; m < pol.cols(); ++m) {
    double best = std::numeric_limits<double>::infinity();
    for (double g = 0.01; g <= max_gain + 1e-12; g += 0.01) {
      const double r = integrator_residual(pol.col(m), lag_frames, g, commands);
      if (r < best) {
        best = r;
        gains[m] = g;
      }
    }
  }
  return gains;
}

std::vector<LinearPredictor> fit_modal_predictors(const Eigen::MatrixXd& pol, int lag_frames, int history_frames,
                                                  double regularization) {
  PredictorOptions options;
  options.history_frames = history_frames;
  options.regularization = regularization;
  return fit_predictors(pol, lag_frames, options);
}

ModalPredictiveController::ModalPredictiveController(ModalBasis basis, std::vector<LinearPredictor> predictors,
                                                     int lag_frames)
    : basis_(std::move(basis)), predictors_(std::move(predictors)), lag_(lag_frames) {
  if (static_cast<int>(predictors_.size()) != basis_.modes()) {
    fail("modal predictive controller: {} predictors for {} modes", predictors_.size(), basis_.modes());
  }
  if (lag_ < 1) fail("modal predictive controller: lag {} frames must be at least 1", lag_);
  history_ = 0;
  for (const LinearPredictor& p : predictors_) {
    if (p.horizon_frames != lag_ || !p.average_frames.empty()) {
      fail("modal predictive controller: every predictor must look {} frames ahead without averages", lag_);
    }
    history_ = std::max(history_, static_cast<int>(p.history()));
  }
  const auto modes = static_cast<Eigen::Index>(basis_.modes());
  pol_.resize(modes, history_);
  queued_.resize(modes, lag_);
  position_.resize(modes);
  c_.resize(modes);
  previous_.resize(modes);
  command_.resize(modes);
  reset();
}

void ModalPredictiveController::reset() {
  // Before a value is seen, the history reads as each mode's mean (the predictor's own convention).
  for (Eigen::Index m = 0; m < pol_.rows(); ++m) pol_.row(m).setConstant(predictors_[m].mean);
  queued_.setZero();
  position_.setZero();
  frame_ = 0;
}

void ModalPredictiveController::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                                    const Eigen::Ref<const Eigen::VectorXd>& previous,
                                    Eigen::Ref<Eigen::VectorXd> action) {
  // The mirror: a_{t-1} joins the queue; a_{t-lag} has arrived (DM_t = DM_{t-1} + a_{t-lag}).
  if (frame_ > 0) {
    basis_.project(previous, previous_);
    queued_.col((frame_ - 1) % lag_) = previous_;
  }
  if (frame_ >= lag_) position_ += queued_.col((frame_ - lag_) % lag_);
  // The pseudo-open-loop coefficients p_t = R o_t + DM_t, into the history ring (column t mod n).
  basis_.coefficients(observation, c_);
  const Eigen::Index slot = frame_ % history_;
  pol_.col(slot) = c_ + position_;
  // p^_{t+lag} per mode, and the command that brings the mirror there: minus the commands still on their way.
  for (Eigen::Index m = 0; m < pol_.rows(); ++m) {
    const LinearPredictor& p = predictors_[m];
    double prediction = p.mean;
    for (Eigen::Index k = 0; k < p.history(); ++k) {
      prediction += p.coefficients[k] * (pol_(m, (slot - k + history_) % history_) - p.mean);
    }
    double pending = 0.0;
    for (int j = 1; j < lag_; ++j) {
      if (frame_ - j >= 0) pending += queued_(m, (frame_ - j) % lag_);
    }
    command_[m] = prediction - position_[m] - pending;
  }
  basis_.commands(command_, action);
  ++frame_;
}

}  // namespace aorl::control
