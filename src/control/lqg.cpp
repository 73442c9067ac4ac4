#include "aorl/control/lqg.hpp"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"

namespace aorl::control {

Eigen::MatrixXd solve_dare(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& b,
                           const Eigen::Ref<const Eigen::MatrixXd>& q, const Eigen::Ref<const Eigen::MatrixXd>& r) {
  const Eigen::Index n = a.rows(), m = b.cols();
  if (a.cols() != n || b.rows() != n || q.rows() != n || q.cols() != n || r.rows() != m || r.cols() != m) {
    fail("solve_dare: inconsistent sizes A {}x{}, B {}x{}, Q {}x{}, R {}x{}", a.rows(), a.cols(), b.rows(), b.cols(),
         q.rows(), q.cols(), r.rows(), r.cols());
  }
  // Structure-preserving doubling for X = A^T X (I + G X)^-1 A + H, G = B R^-1 B^T, H = Q:
  //   W = I + G_k H_k, A_{k+1} = A_k W^-1 A_k, G_{k+1} = G_k + A_k W^-1 G_k A_k^T, H_{k+1} = H_k + A_k^T H_k W^-1 A_k.
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd ak = a;
  Eigen::MatrixXd gk = b * r.ldlt().solve(b.transpose());
  Eigen::MatrixXd hk = q;
  gk = 0.5 * (gk + gk.transpose()).eval();
  hk = 0.5 * (hk + hk.transpose()).eval();
  for (int it = 0; it < 100; ++it) {
    const Eigen::PartialPivLU<Eigen::MatrixXd> w(identity + gk * hk);
    const Eigen::MatrixXd w_a = w.solve(ak);  // W^-1 A_k
    const Eigen::MatrixXd w_g = w.solve(gk);  // W^-1 G_k
    Eigen::MatrixXd h_next = hk + ak.transpose() * hk * w_a;
    Eigen::MatrixXd g_next = gk + ak * w_g * ak.transpose();
    ak = (ak * w_a).eval();
    h_next = 0.5 * (h_next + h_next.transpose()).eval();
    g_next = 0.5 * (g_next + g_next.transpose()).eval();
    const double change = (h_next - hk).norm();
    const double size = h_next.norm();
    hk = std::move(h_next);
    gk = std::move(g_next);
    if (!hk.allFinite()) break;
    if (change <= 1e-12 * std::max(size, 1e-300)) return hk;
  }
  fail(
      "solve_dare: the doubling algorithm did not converge (is (A, B) stabilisable and every unstable mode seen by "
      "Q?)");
}

KalmanDesign steady_state_kalman(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& c,
                                 const Eigen::Ref<const Eigen::MatrixXd>& q,
                                 const Eigen::Ref<const Eigen::MatrixXd>& r) {
  KalmanDesign k;
  // The filter equation is the control equation of the dual system (A^T, C^T).
  k.prior_covariance = solve_dare(a.transpose(), c.transpose(), q, r);
  const Eigen::MatrixXd s = c * k.prior_covariance * c.transpose() + r;
  k.gain = k.prior_covariance * c.transpose() * s.inverse();
  return k;
}

LqgAxisDesign design_lqg_axis(const AxisDisturbanceModel& model, double rate_hz, int lag_frames,
                              const LqgOptions& options) {
  if (lag_frames < 1) fail("lqg: lag {} must be at least 1 frame", lag_frames);
  if (!(options.command_penalty > 0.0)) fail("lqg: command_penalty = {} must be positive", options.command_penalty);
  const auto order = static_cast<Eigen::Index>(model.turbulence.coefficients.size());
  if (order < 1) fail("lqg: the background model needs an AR order of at least 1");
  const auto n_d = static_cast<Eigen::Index>(2 * model.vibrations.size()) + order;
  LqgAxisDesign d;

  // disturbance model: one AR(2) block per vibration mode, then the background AR(p) in companion form.
  d.a_d = Eigen::MatrixXd::Zero(n_d, n_d);
  d.c_d = Eigen::MatrixXd::Zero(1, n_d);
  d.q_d = Eigen::MatrixXd::Zero(n_d, n_d);
  constexpr double kMinInnovation = 1e-14;  // keeps every mode reachable by the noise
  Eigen::Index i = 0;
  for (const Resonance& mode : model.vibrations) {
    const Eigen::Vector2d ar = mode.ar_coefficients(rate_hz);
    d.a_d(i, i) = ar[0];
    d.a_d(i, i + 1) = ar[1];
    d.a_d(i + 1, i) = 1.0;
    d.c_d(0, i) = 1.0;
    d.q_d(i, i) = std::max(mode.innovation_variance(rate_hz), kMinInnovation);
    i += 2;
  }
  for (Eigen::Index k = 0; k < order; ++k) {
    d.a_d(i, i + k) = model.turbulence.coefficients[k];
    if (k > 0) d.a_d(i + k, i + k - 1) = 1.0;
  }
  d.c_d(0, i) = 1.0;
  d.q_d(i, i) = std::max(model.turbulence.innovation_variance, kMinInnovation);
  d.r = std::max(model.noise_variance, kMinInnovation);

  // filter: steady-state Kalman on the disturbance states.
  d.kalman = steady_state_kalman(d.a_d, d.c_d, d.q_d, Eigen::MatrixXd::Constant(1, 1, d.r));

  // regulator: whole state [x; DM_t; a_{t-1} .. a_{t-tau+1}].
  const Eigen::Index dm = n_d, n = n_d + lag_frames;
  d.a = Eigen::MatrixXd::Zero(n, n);
  d.b = Eigen::MatrixXd::Zero(n, 1);
  d.a.topLeftCorner(n_d, n_d) = d.a_d;
  d.a(dm, dm) = 1.0;
  if (lag_frames == 1) {
    d.b(dm, 0) = 1.0;  // DM_{t+1} = DM_t + a_t
  } else {
    d.a(dm, n - 1) = 1.0;  // DM_{t+1} = DM_t + a_{t+1-tau}, the oldest queued command
    d.b(dm + 1, 0) = 1.0;  // a_t joins the queue
    for (Eigen::Index k = dm + 2; k < n; ++k) d.a(k, k - 1) = 1.0;
  }
  d.cost = Eigen::MatrixXd::Zero(1, n);
  d.cost.leftCols(n_d) = d.c_d;
  d.cost(0, dm) = -1.0 / units::kRadPerLambdaD;  // residual r_t = C_d x_t - DM_t / c, lambda/D
  const Eigen::MatrixXd rho = Eigen::MatrixXd::Constant(1, 1, options.command_penalty);
  d.riccati = solve_dare(d.a, d.b, d.cost.transpose() * d.cost, rho);
  const Eigen::MatrixXd btx = d.b.transpose() * d.riccati;
  d.feedback = (rho + btx * d.b).inverse() * btx * d.a;
  return d;
}

Lqg::Lqg(const DisturbanceModel& model, int lag_frames, const LqgOptions& options) : lag_(lag_frames) {
  if (model.axes.empty()) fail("lqg: the disturbance model has no axes");
  for (const AxisDisturbanceModel& axis : model.axes) {
    designs_.push_back(design_lqg_axis(axis, model.rate_hz, lag_frames, options));
    const Eigen::Index n_d = designs_.back().a_d.rows();
    state_.push_back({Eigen::VectorXd::Zero(n_d), Eigen::VectorXd::Zero(n_d), Eigen::VectorXd::Zero(lag_frames)});
  }
}

void Lqg::reset() {
  for (AxisState& s : state_) {
    s.prior.setZero();
    s.posterior.setZero();
    s.known.setZero();
  }
}

void Lqg::act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
              Eigen::Ref<Eigen::VectorXd> action) {
  for (std::size_t axis = 0; axis < designs_.size(); ++axis) {
    const LqgAxisDesign& d = designs_[axis];
    AxisState& s = state_[axis];
    const auto i = static_cast<Eigen::Index>(axis);
    // the known states: DM_t = DM_{t-1} + a_{t-tau}, then the queue shifts and takes a_{t-1}.
    Eigen::VectorXd& k = s.known;
    if (lag_ == 1) {
      k[0] += previous[i];
    } else {
      k[0] += k[lag_ - 1];
      for (int j = lag_ - 1; j > 1; --j) k[j] = k[j - 1];
      k[1] = previous[i];
    }
    // filter: measurement update with the pseudo-open-loop value y_t = o_t + DM_t / c.
    const double y = observation[i] + k[0] / units::kRadPerLambdaD;
    const double innovation = y - d.c_d.row(0).dot(s.prior);
    s.posterior = s.prior + d.kalman.gain.col(0) * innovation;
    // regulate: a_t = -K [x^_{t|t}; DM_t; queue].
    const Eigen::Index n_d = s.posterior.size();
    action[i] = -(d.feedback.head(n_d).dot(s.posterior) + d.feedback.tail(lag_).dot(k));
    // predict the disturbance states for the next frame.
    s.prior.noalias() = d.a_d * s.posterior;
  }
}

Lqg fit_lqg(const config::Scenario& scenario, double seconds, std::uint64_t seed, double gain,
            const IdentificationOptions& identification, const LqgOptions& options) {
  const int lag = scenario.loop.lag_frames;
  const control::Telemetry run =
      identification_run(scenario, seconds, seed, gain > 0.0 ? gain : default_identification_gain(lag));
  return Lqg(identify_disturbance(pseudo_open_loop(run), scenario.loop.rate_hz, identification), lag, options);
}

}  // namespace aorl::control
