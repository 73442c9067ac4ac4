#include "aorl/control/predictive.hpp"

#include <algorithm>

#include <Eigen/Cholesky>

#include "aorl/control/identification.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"

namespace aorl::control {

LinearPredictor fit_predictor(const Eigen::Ref<const Eigen::VectorXd>& series, int horizon_frames,
                              const PredictorOptions& options) {
  const int n = options.history_frames;
  const int h = horizon_frames;
  if (n < 1) fail("predictor: history_frames = {} must be at least 1", n);
  if (h < 1) fail("predictor: horizon_frames = {} must be at least 1", h);
  if (!(options.regularization >= 0.0)) fail("predictor: regularization = {} must be >= 0", options.regularization);
  const Eigen::Index length = series.size();
  if (length < 4 * (n + h)) {
    fail("predictor: {} frames of telemetry are too few for a history of {} and a horizon of {} (need {})", length, n,
         h, 4 * (n + h));
  }
  LinearPredictor p;
  p.horizon_frames = h;
  p.mean = series.mean();
  const Eigen::VectorXd x = series.array() - p.mean;

  // normal equations: rows t = n-1 .. length-1-h, regressors x_t .. x_{t-n+1}, target x_{t+h}; accumulated in
  // blocks of rows so that the regression matrix is never held whole.
  const Eigen::Index first = n - 1, last = length - 1 - h, rows = last - first + 1;
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  double target_power = 0.0;
  constexpr Eigen::Index kBlock = 4096;
  Eigen::MatrixXd block;
  for (Eigen::Index start = first; start <= last; start += kBlock) {
    const Eigen::Index count = std::min(kBlock, last - start + 1);
    block.resize(count, n);
    for (Eigen::Index r = 0; r < count; ++r) {
      for (int k = 0; k < n; ++k) block(r, k) = x[start + r - k];
    }
    const auto target = x.segment(start + h, count);
    gram.selfadjointView<Eigen::Lower>().rankUpdate(block.transpose());
    rhs.noalias() += block.transpose() * target;
    target_power += target.squaredNorm();
  }
  gram = gram.selfadjointView<Eigen::Lower>();

  // ridge solve.
  const double lambda = options.regularization * gram.trace() / n;
  Eigen::MatrixXd regularised = gram;
  regularised.diagonal().array() += lambda;
  p.coefficients = regularised.ldlt().solve(rhs);
  p.fit_error_variance =
      std::max(0.0, (target_power - 2.0 * p.coefficients.dot(rhs) + p.coefficients.dot(gram * p.coefficients)) /
                        static_cast<double>(rows));
  if (options.startup) {
    for (int m = 1; m < n; m *= 2) p.startup.push_back(fit_predictor(series, h, {m, options.regularization}));
  }
  return p;
}

std::vector<LinearPredictor> fit_predictors(const Eigen::Ref<const Eigen::MatrixXd>& pol, int horizon_frames,
                                            const PredictorOptions& options) {
  std::vector<LinearPredictor> predictors;
  for (Eigen::Index c = 0; c < pol.cols(); ++c)
    predictors.push_back(fit_predictor(pol.col(c), horizon_frames, options));
  return predictors;
}

PredictiveController::PredictiveController(std::vector<LinearPredictor> predictors, int lag_frames)
    : predictors_(std::move(predictors)), lag_(lag_frames) {
  if (predictors_.empty()) fail("predictive controller: no predictor");
  if (lag_ < 1) fail("predictive controller: lag {} must be at least 1 frame", lag_);
  Eigen::Index longest = 0;
  for (const LinearPredictor& p : predictors_) {
    if (p.horizon_frames != lag_) {
      fail("predictive controller: a predictor {} frames ahead does not match the loop's lag of {} frames",
           p.horizon_frames, lag_);
    }
    if (p.coefficients.size() < 1) fail("predictive controller: a predictor has no coefficients");
    longest = std::max(longest, p.coefficients.size());
  }
  const auto axes = static_cast<Eigen::Index>(predictors_.size());
  history_.resize(longest, axes);
  queued_.resize(std::max(1, lag_ - 1), axes);
  committed_.resize(axes);
  reset();
}

void PredictiveController::reset() {
  for (Eigen::Index i = 0; i < history_.cols(); ++i)
    history_.col(i).setConstant(predictors_[static_cast<std::size_t>(i)].mean);
  queued_.setZero();
  committed_.setZero();
  frame_ = 0;
}

namespace {

// The predictor to use when `seen` past values are known: p itself once it has them all, else its longest startup
// predictor that has them all (p itself when it has no startup predictors).
const LinearPredictor& predictor_at(const LinearPredictor& p, Eigen::Index seen) {
  if (seen >= p.coefficients.size() || p.startup.empty()) return p;
  const LinearPredictor* chosen = &p.startup.front();
  for (const LinearPredictor& s : p.startup) {
    if (s.coefficients.size() <= seen) chosen = &s;
  }
  return *chosen;
}

}  // namespace

void PredictiveController::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                               const Eigen::Ref<const Eigen::VectorXd>& previous, Eigen::Ref<Eigen::VectorXd> action) {
  const Eigen::Index size = history_.rows();
  const auto slot = static_cast<Eigen::Index>(frame_ % static_cast<std::size_t>(size));
  for (Eigen::Index i = 0; i < history_.cols(); ++i) {
    const LinearPredictor& p = predictors_[static_cast<std::size_t>(i)];
    // the corrector: committed = a_0 + .. + a_{t-1} = DM_{t+lag-1}; DM_t = committed - (a_{t-lag+1} + .. + a_{t-1}).
    committed_[i] += previous[i];
    double dm = committed_[i];
    if (lag_ > 1) {
      queued_(static_cast<Eigen::Index>(frame_ % static_cast<std::size_t>(lag_ - 1)), i) = previous[i];
      for (Eigen::Index k = 0; k < lag_ - 1; ++k) dm -= queued_(k, i);
    }
    // sense: the pseudo-open-loop value, then predict it lag frames ahead.
    history_(slot, i) = observation[i] + dm / units::kRadPerLambdaD;
    const LinearPredictor& q = predictor_at(p, std::min(static_cast<Eigen::Index>(frame_) + 1, size));
    double prediction = q.mean;
    const auto n = q.coefficients.size();
    for (Eigen::Index k = 0; k < n; ++k) {
      prediction += q.coefficients[k] * (history_((slot - k + size) % size, i) - q.mean);
    }
    // act: the command that puts the corrector at the prediction when it arrives.
    action[i] = units::kRadPerLambdaD * prediction - committed_[i];
  }
  ++frame_;
}

PredictiveController fit_predictive(const config::Scenario& scenario, double seconds, std::uint64_t seed,
                                    const PredictorOptions& options, double gain) {
  const int lag = scenario.loop.lag_frames;
  const loop::Telemetry run =
      identification_run(scenario, seconds, seed, gain > 0.0 ? gain : default_identification_gain(lag));
  return PredictiveController(fit_predictors(pseudo_open_loop(run), lag, options), lag);
}

}  // namespace aorl::control
