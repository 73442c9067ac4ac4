// Modal control of the high-order loop: the reconstructor inverts the interaction matrix on its kept modes, the
// per-mode gain search follows the signal-to-noise of each mode, and in closed loop the integrator and the
// predictive controller correct the turbulence.

#include <gtest/gtest.h>

#include <cmath>

#include "aorl/config/scenario.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/control/modal.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace {

using aorl::control::ModalBasis;

TEST(ModalBasis, InvertsTheInteractionMatrixOnItsKeptModes) {
  aorl::Rng rng(1);
  Eigen::MatrixXd d(40, 12);
  for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = aorl::standard_normal(rng);
  d.col(11) = d.col(0) + 1e-6 * d.col(1);  // a nearly unseen combination
  const ModalBasis all(d, 0.0), filtered(d, 1e-3);
  EXPECT_EQ(all.modes(), 12);
  EXPECT_EQ(filtered.modes(), 11);
  // x in the kept modes: V (R (D x)) = x.
  Eigen::VectorXd x(12), c(11), back(12), y(11);
  for (int i = 0; i < 12; ++i) x[i] = aorl::standard_normal(rng);
  filtered.project(x, y);
  filtered.commands(y, x);  // x now lies in the kept modes
  filtered.coefficients(d * x, c);
  filtered.commands(c, back);
  EXPECT_LT((back - x).norm(), 1e-8 * x.norm());
  EXPECT_THROW(ModalBasis(d, 1.0), aorl::Error);
}

TEST(ModalBasis, SlavedActuatorsFollowTheirControlledNeighbours) {
  // The preset's 17 x 17 mirror: the corners lie outside the pupil, the middle of the edge rows on its rim.
  aorl::loop::HighOrderEnvironment env(aorl::config::load_scenario("highorder"));
  const Eigen::MatrixXd& d = env.interaction_matrix();
  EXPECT_TRUE(aorl::control::slaving_matrix(d, 17, 0.0).isIdentity());
  const Eigen::MatrixXd s = aorl::control::slaving_matrix(d, 17, 0.1);
  ASSERT_EQ(s.rows(), 289);
  EXPECT_LT(s.cols(), 289);
  EXPECT_GT(s.cols(), 200);
  const Eigen::VectorXd seen = d.colwise().norm();
  int slaved = 0;
  for (Eigen::Index j = 0; j < s.rows(); ++j) {
    const double sum = s.row(j).sum();
    if (seen[j] >= 0.1 * seen.maxCoeff()) {
      EXPECT_DOUBLE_EQ(s.row(j).maxCoeff(), 1.0);
      EXPECT_DOUBLE_EQ(sum, 1.0);
    } else {
      ++slaved;
      EXPECT_TRUE(std::abs(sum - 1.0) < 1e-12 || sum == 0.0) << "actuator " << j;  // a mean, or at rest
    }
  }
  EXPECT_EQ(slaved, 289 - s.cols());
  EXPECT_DOUBLE_EQ(s.row(0).sum(), 0.0);  // the corner: no controlled neighbour
  // The slaved basis: orthonormal modes whose commands keep every slaved actuator at its neighbours' mean.
  const ModalBasis basis(d, 0.05, s);
  Eigen::VectorXd c = Eigen::VectorXd::Ones(basis.modes()), a(289), back(basis.modes());
  basis.commands(c, a);
  basis.project(a, back);
  EXPECT_LT((back - c).norm(), 1e-9 * c.norm());
  Eigen::VectorXd u(s.cols());  // the controlled actuators' commands, in their order
  for (Eigen::Index j = 0, c = 0; j < s.rows(); ++j) {
    if (seen[j] >= 0.1 * seen.maxCoeff()) u[c++] = a[j];
  }
  const Eigen::VectorXd expected = s * u;
  EXPECT_LT((expected - a).norm(), 1e-9 * a.norm());
  EXPECT_THROW(ModalBasis(d, 0.05, Eigen::MatrixXd::Identity(10, 10)), aorl::Error);
  EXPECT_THROW(aorl::control::slaving_matrix(d, 16, 0.1), aorl::Error);
}

TEST(ModalIntegrator, EachModeLeaksAtItsOwnRate) {
  aorl::Rng rng(3);
  Eigen::MatrixXd d(30, 10);
  for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = aorl::standard_normal(rng);
  const ModalBasis basis(d, 0.0);
  Eigen::VectorXd leaks = Eigen::VectorXd::Constant(10, 0.01);
  leaks[3] = 0.2;
  aorl::control::ModalIntegrator integrator(basis, Eigen::VectorXd::Zero(1), leaks);
  // The mirror holds one unit of modes 3 and 5 (the sum of the previous commands): with no signal each bleeds off
  // at its own leak.
  Eigen::VectorXd c = Eigen::VectorXd::Zero(10), previous(10), action(10), leaked(10);
  c[3] = 1.0;
  c[5] = 1.0;
  basis.commands(c, previous);
  integrator.act(Eigen::VectorXd::Zero(30), previous, action);
  basis.project(action, leaked);
  EXPECT_NEAR(leaked[3], -0.2, 1e-12);
  EXPECT_NEAR(leaked[5], -0.01, 1e-12);
  EXPECT_NEAR(leaked[0], 0.0, 1e-12);
  EXPECT_EQ(integrator.leaks(), leaks);
  leaks[2] = 1.0;
  EXPECT_THROW(aorl::control::ModalIntegrator(basis, Eigen::VectorXd::Zero(1), leaks), aorl::Error);
  EXPECT_THROW(aorl::control::ModalIntegrator(basis, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(3)),
               aorl::Error);
}

TEST(ModalGains, FollowEachModesSignalToNoise) {
  // Mode 0: a random walk seen without noise wants a high gain; mode 1: the same walk under strong white noise a
  // low one; mode 2: white noise alone the lowest.
  aorl::Rng rng(2);
  const int n = 20000;
  Eigen::MatrixXd pol(n, 3);
  double walk = 0.0;
  for (int t = 0; t < n; ++t) {
    walk += 0.1 * aorl::standard_normal(rng);
    pol(t, 0) = walk;
    pol(t, 1) = walk + 1.0 * aorl::standard_normal(rng);
    pol(t, 2) = aorl::standard_normal(rng);
  }
  const Eigen::VectorXd g = aorl::control::optimal_modal_gains(pol, 2);
  EXPECT_GT(g[0], 0.4);
  EXPECT_LT(g[0], 1.0);  // lag 2: stable below 1
  EXPECT_LT(g[1], g[0]);
  EXPECT_LT(g[2], g[1]);
  EXPECT_LE(g[2], 0.02);
}

// 8 x 8 lenslets, 9 x 9 actuators on 32 pupil pixels: the loop at a tenth of the preset's cost; r0 = 0.4 m keeps the
// 1 m lenslets at the preset's d / r0.
aorl::config::Scenario small() {
  return aorl::config::load_scenario("highorder", {"telescope.pupil_samples=32", "wfs.lenslets=8",
                                                   "dm.actuators_across=9", "science.focal_num_airy=6.0",
                                                   "atmosphere.r0_m=0.4", "wfs.photons_per_frame=1e5",
                                                   "loop.episode_length=3000"});
}

double mean_residual_nm(aorl::loop::HighOrderEnvironment& env, aorl::control::Controller& controller,
                        std::uint64_t seed, int frames, int skip) {
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(env.action_size()), action(env.action_size());
  env.reset(seed);
  controller.reset();
  double sum = 0.0;
  for (int k = 0; k < frames; ++k) {
    controller.act(env.current().observation, previous, action);
    previous = env.step(action).applied;
    if (k >= skip) sum += env.residual_rms_nm() * env.residual_rms_nm();
  }
  return std::sqrt(sum / (frames - skip));
}

TEST(ModalControl, IntegratorAndPredictorCorrectTheTurbulence) {
  aorl::loop::HighOrderEnvironment env(small());
  const ModalBasis basis(env.interaction_matrix(), 0.02);
  aorl::control::OpenLoop open;
  aorl::control::ModalIntegrator integrator(basis, Eigen::VectorXd::Constant(1, 0.4));
  const double open_nm = mean_residual_nm(env, open, 5, 1000, 100);
  const double integrator_nm = mean_residual_nm(env, integrator, 5, 1000, 100);
  EXPECT_LT(integrator_nm, 0.5 * open_nm) << "open " << open_nm << " nm, integrator " << integrator_nm << " nm";

  // Per-mode gains and predictors from 2000 frames of the integrator's pseudo-open loop on another seed.
  const Eigen::MatrixXd pol = aorl::control::record_pseudo_open_loop(env, integrator, basis, 77, 2000);
  const Eigen::VectorXd gains = aorl::control::optimal_modal_gains(pol, 2);
  aorl::control::ModalIntegrator tuned(basis, gains);
  const double tuned_nm = mean_residual_nm(env, tuned, 5, 1000, 100);
  EXPECT_LT(tuned_nm, 1.02 * integrator_nm) << "tuned " << tuned_nm << " nm";
  aorl::control::ModalPredictiveController predictive(basis, aorl::control::fit_modal_predictors(pol, 2, 8), 2);
  const double predictive_nm = mean_residual_nm(env, predictive, 5, 1000, 100);
  EXPECT_LT(predictive_nm, 1.02 * tuned_nm) << "predictive " << predictive_nm << " nm, tuned " << tuned_nm;
}

}  // namespace
