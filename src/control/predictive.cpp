#include "aorl/control/predictive.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "aorl/control/identification.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"

namespace aorl::control {

ExponentialAverages::ExponentialAverages(std::vector<double> time_constants_frames) {
  for (const double tau : time_constants_frames) {
    if (!(tau >= 1.0) || !std::isfinite(tau)) fail("exponential average: time constant {} frames must be >= 1", tau);
    alpha_.push_back(1.0 / tau);
  }
  reset();
}

void ExponentialAverages::reset() {
  sum_.assign(alpha_.size(), 0.0);
  weight_.assign(alpha_.size(), 0.0);
}

void ExponentialAverages::push(double x) {
  for (std::size_t j = 0; j < alpha_.size(); ++j) {
    sum_[j] += alpha_[j] * (x - sum_[j]);
    weight_[j] += alpha_[j] * (1.0 - weight_[j]);
  }
}

Eigen::Index LinearPredictor::settle_frames() const {
  if (average_frames.empty()) return 0;
  return static_cast<Eigen::Index>(std::ceil(kSettleTimeConstants * average_frames.back()));
}

namespace {

// One predictor, without its startup and settling predictors.
LinearPredictor fit_single(const Eigen::Ref<const Eigen::VectorXd>& series, int horizon_frames,
                           const PredictorOptions& options) {
  const int n = options.history_frames;
  const int h = horizon_frames;
  if (n < 1) fail("predictor: history_frames = {} must be at least 1", n);
  if (h < 1) fail("predictor: horizon_frames = {} must be at least 1", h);
  if (!(options.regularization >= 0.0)) fail("predictor: regularization = {} must be >= 0", options.regularization);
  const Eigen::Index length = series.size();
  LinearPredictor p;
  p.horizon_frames = h;
  p.average_frames = options.average_frames;
  std::sort(p.average_frames.begin(), p.average_frames.end());
  ExponentialAverages averages(p.average_frames);  // (checks the time constants)
  const Eigen::Index settle = p.settle_frames();
  if (length - settle < 4 * (n + h)) {
    fail("predictor: {} frames of telemetry are too few for a history of {} and a horizon of {}{} (need {})", length,
         n, h, settle > 0 ? fmt::format(" after {} frames for the averages to settle", settle) : std::string(),
         settle + 4 * (n + h));
  }
  p.mean = series.mean();
  const Eigen::VectorXd x = series.array() - p.mean;
  // the averages at every frame, from the series' start, as the controller computes them from its reset.
  const auto na = static_cast<Eigen::Index>(averages.size());
  Eigen::MatrixXd averaged(length, na);
  for (Eigen::Index t = 0; t < length; ++t) {
    averages.push(x[t]);
    for (Eigen::Index j = 0; j < na; ++j) averaged(t, j) = averages.value(static_cast<std::size_t>(j));
  }

  // normal equations: rows t = max(n-1, settle) .. length-1-h, regressors x_t .. x_{t-n+1} and the averages at t,
  // target x_{t+h}; accumulated in blocks of rows so that the regression matrix is never held whole.
  const Eigen::Index first = std::max<Eigen::Index>(n - 1, settle), last = length - 1 - h;
  const Eigen::Index rows = last - first + 1, m = n + na;
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(m, m);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m);
  double target_power = 0.0;
  constexpr Eigen::Index kBlock = 4096;
  Eigen::MatrixXd block;
  for (Eigen::Index start = first; start <= last; start += kBlock) {
    const Eigen::Index count = std::min(kBlock, last - start + 1);
    block.resize(count, m);
    for (Eigen::Index r = 0; r < count; ++r) {
      for (int k = 0; k < n; ++k) block(r, k) = x[start + r - k];
      for (Eigen::Index j = 0; j < na; ++j) block(r, n + j) = averaged(start + r, j);
    }
    const auto target = x.segment(start + h, count);
    gram.selfadjointView<Eigen::Lower>().rankUpdate(block.transpose());
    rhs.noalias() += block.transpose() * target;
    target_power += target.squaredNorm();
  }
  gram = gram.selfadjointView<Eigen::Lower>();

  // ridge solve.
  const double lambda = options.regularization * gram.trace() / static_cast<double>(m);
  Eigen::MatrixXd regularised = gram;
  regularised.diagonal().array() += lambda;
  p.coefficients = regularised.ldlt().solve(rhs);
  p.fit_error_variance =
      std::max(0.0, (target_power - 2.0 * p.coefficients.dot(rhs) + p.coefficients.dot(gram * p.coefficients)) /
                        static_cast<double>(rows));
  return p;
}

}  // namespace

LinearPredictor fit_predictor(const Eigen::Ref<const Eigen::VectorXd>& series, int horizon_frames,
                              const PredictorOptions& options) {
  LinearPredictor p = fit_single(series, horizon_frames, options);
  if (options.startup) {
    for (int m = 1; m < options.history_frames; m *= 2) {
      p.startup.push_back(
          fit_single(series, horizon_frames, {.history_frames = m, .regularization = options.regularization}));
    }
  }
  for (std::size_t k = 0; k < p.average_frames.size(); ++k) {
    PredictorOptions fewer{.history_frames = options.history_frames, .regularization = options.regularization};
    fewer.average_frames.assign(p.average_frames.begin(), p.average_frames.begin() + static_cast<std::ptrdiff_t>(k));
    p.settling.push_back(fit_single(series, horizon_frames, fewer));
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
    if (p.history() < 1) fail("predictive controller: a predictor has no coefficients on past values");
    longest = std::max(longest, p.history());
    if (!std::is_sorted(p.average_frames.begin(), p.average_frames.end())) {
      fail("predictive controller: a predictor's average time constants are not in ascending order");
    }
    for (const LinearPredictor& s : p.settling) {
      if (s.history() > p.history() || s.average_frames.size() >= p.average_frames.size() ||
          !std::equal(s.average_frames.begin(), s.average_frames.end(), p.average_frames.begin())) {
        fail("predictive controller: a settling predictor's averages are not the first of its predictor's");
      }
    }
    averages_.emplace_back(p.average_frames);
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
  for (ExponentialAverages& a : averages_) a.reset();
  frame_ = 0;
}

namespace {

// The predictor to use when `seen` past values are known: while fewer than its n, its longest startup predictor that
// has them all; then, while its averages settle, the settling predictor with the most averages settled; p itself
// otherwise (and when it has no such predictors).
const LinearPredictor& predictor_at(const LinearPredictor& p, Eigen::Index seen) {
  if (seen < p.history() && !p.startup.empty()) {
    const LinearPredictor* chosen = &p.startup.front();
    for (const LinearPredictor& s : p.startup) {
      if (s.history() <= seen) chosen = &s;
    }
    return *chosen;
  }
  if (seen < p.settle_frames() && !p.settling.empty()) {
    const LinearPredictor* chosen = &p.settling.front();
    for (const LinearPredictor& s : p.settling) {
      if (s.settle_frames() <= seen) chosen = &s;
    }
    return *chosen;
  }
  return p;
}

}  // namespace

void PredictiveController::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                               const Eigen::Ref<const Eigen::VectorXd>& previous, Eigen::Ref<Eigen::VectorXd> action) {
  const Eigen::Index size = history_.rows();
  // (a settling predictor's averages are the first of its predictor's, in the same order: the same values serve)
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
    ExponentialAverages& averages = averages_[static_cast<std::size_t>(i)];
    averages.push(history_(slot, i) - p.mean);
    const LinearPredictor& q = predictor_at(p, static_cast<Eigen::Index>(frame_) + 1);
    double prediction = q.mean;
    const auto n = q.history();
    for (Eigen::Index k = 0; k < n; ++k) {
      prediction += q.coefficients[k] * (history_((slot - k + size) % size, i) - q.mean);
    }
    for (std::size_t j = 0; j < q.average_frames.size(); ++j) {
      prediction += q.coefficients[n + static_cast<Eigen::Index>(j)] * averages.value(j);
    }
    // act: the command that puts the corrector at the prediction when it arrives.
    action[i] = units::kRadPerLambdaD * prediction - committed_[i];
  }
  ++frame_;
}

PredictiveController fit_predictive(const config::Scenario& scenario, double seconds, std::uint64_t seed,
                                    const PredictorOptions& options, double gain) {
  const int lag = scenario.loop.lag_frames;
  const control::Telemetry run =
      identification_run(scenario, seconds, seed, gain > 0.0 ? gain : default_identification_gain(lag));
  return PredictiveController(fit_predictors(pseudo_open_loop(run), lag, options), lag);
}

}  // namespace aorl::control
