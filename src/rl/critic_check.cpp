#include "aorl/rl/critic_check.hpp"

#include <algorithm>
#include <cmath>

#include "aorl/core/error.hpp"

namespace aorl::rl {

namespace {

// The noise-free episode of `seed` with the command of `frame` offset by `offset` (none if null), its rewards as the
// learner stores them (scaled).
Episode episode_of(Rdpg& learner, std::uint64_t seed, const Eigen::VectorXd* offset, std::int64_t frame) {
  return learner.collect(seed, 0.0, false, offset, frame).episode;
}

// G_t = sum_{k < horizon} gamma^k r_{t+1+k}, the rewards that exist (a terminal episode ends its return).
double discounted_return(const Episode& e, std::int64_t t, std::int64_t horizon, double gamma) {
  double g = 0.0, weight = 1.0;
  for (std::int64_t k = 0; k < horizon && t + k < e.length; ++k) {
    g += weight * e.rewards[static_cast<std::size_t>(t + k)];
    weight *= gamma;
  }
  return g;
}

// Q(h_t, a_t) and dQ/da at a_t for every transition of `e`, the critic's LSTM run from the episode start.
std::pair<torch::Tensor, torch::Tensor> critic_along(Rdpg& learner, const Episode& e) {
  const NetworkConfig& n = learner.network;
  ReplayBuffer one(n, 1);
  one.add(e);
  const SequenceBatch b = one.make_batch({{0, 0}}, e.length, 0, learner.device);
  torch::Tensor features;
  {
    torch::NoGradGuard no_grad;
    LstmState state = learner.critic->lstm->zero_state(1);
    features = learner.critic->features(b.inputs.slice(0, 0, e.length), state);
  }
  torch::AutoGradMode with_gradients(true);  // also under a caller's NoGradGuard
  torch::Tensor actions = b.actions.clone().set_requires_grad(true);
  const torch::Tensor q = learner.critic->head(features, actions);
  // autograd::grad, not backward(): nothing accumulates in the critic's parameters.
  const torch::Tensor gradient = torch::autograd::grad({q.sum()}, {actions})[0];
  return {q.detach().to(torch::kCPU).reshape({e.length}), gradient.to(torch::kCPU).reshape({e.length, n.action_size})};
}

double correlation(const std::vector<double>& x, const std::vector<double>& y) {
  const auto n = static_cast<double>(x.size());
  double mx = 0.0, my = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) mx += x[i] / n, my += y[i] / n;
  double sxy = 0.0, sxx = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0.0 && syy > 0.0 ? sxy / std::sqrt(sxx * syy) : 0.0;
}

}  // namespace

CriticCheck check_critic(Rdpg& learner, const CriticCheckOptions& options) {
  const double gamma = learner.config.gamma;
  const auto T = static_cast<std::int64_t>(learner.env.episode_length());
  const auto A = learner.network.action_size;
  CriticCheck out;
  out.horizon = options.horizon > 0
                    ? options.horizon
                    : std::min<std::int64_t>(T / 2, static_cast<std::int64_t>(std::ceil(std::log(1e-3) /
                                                                                        std::log(gamma))));
  out.truncation_weight = std::pow(gamma, static_cast<double>(out.horizon));
  out.delta_rad = options.delta_rad > 0.0 ? options.delta_rad : 0.01 * learner.network.action_limit;
  const std::vector<std::uint64_t> seeds = options.seeds.empty() ? learner.eval_seeds() : options.seeds;
  if (seeds.empty()) fail("critic check: no episodes (no seeds and no evaluation episodes)");

  std::vector<double> q_values, returns;
  for (const std::uint64_t seed : seeds) {
    const Episode base = episode_of(learner, seed, nullptr, 0);
    const std::int64_t last = base.length - out.horizon;  // the last frame with a full horizon of rewards
    if (last < 0) {
      fail("critic check: an episode of {} transitions is shorter than the horizon of {} frames (episode seed {})",
           base.length, out.horizon, seed);
    }
    const std::int64_t first = std::min(options.first_frame, last);
    const auto [q, gradient] = critic_along(learner, base);
    for (std::int64_t t = first; t <= last; ++t) {
      q_values.push_back(q[t].item<double>());
      returns.push_back(discounted_return(base, t, out.horizon, gamma));
    }
    const std::int64_t n = std::max<std::int64_t>(1, std::min(options.frames_per_episode, last - first + 1));
    for (std::int64_t j = 0; j < n; ++j) {
      const std::int64_t t = n == 1 ? first : first + j * (last - first) / (n - 1);
      for (std::int64_t i = 0; i < A; ++i) {
        Eigen::VectorXd offset = Eigen::VectorXd::Zero(A);
        offset[i] = out.delta_rad;
        const double plus = discounted_return(episode_of(learner, seed, &offset, t), t, out.horizon, gamma);
        offset[i] = -out.delta_rad;
        const double minus = discounted_return(episode_of(learner, seed, &offset, t), t, out.horizon, gamma);
        out.samples.push_back({seed, t, i, gradient[t][i].item<double>(), (plus - minus) / (2.0 * out.delta_rad)});
      }
    }
  }

  double cc = 0.0, mm = 0.0, cm = 0.0;
  std::size_t agree = 0;
  for (const auto& s : out.samples) {
    cc += s.critic_gradient * s.critic_gradient;
    mm += s.measured_gradient * s.measured_gradient;
    cm += s.critic_gradient * s.measured_gradient;
    if ((s.critic_gradient > 0.0) == (s.measured_gradient > 0.0)) ++agree;
  }
  out.cosine = cc > 0.0 && mm > 0.0 ? cm / std::sqrt(cc * mm) : 0.0;
  out.sign_agreement = static_cast<double>(agree) / static_cast<double>(out.samples.size());
  out.slope = mm > 0.0 ? cm / mm : 0.0;
  for (std::size_t k = 0; k < q_values.size(); ++k) {
    out.q_mean += q_values[k] / static_cast<double>(q_values.size());
    out.return_mean += returns[k] / static_cast<double>(returns.size());
  }
  out.q_return_correlation = correlation(q_values, returns);
  return out;
}

nlohmann::json to_json(const CriticCheck& check) {
  nlohmann::json samples = nlohmann::json::array();
  for (const auto& s : check.samples) {
    samples.push_back({{"seed", s.seed},
                       {"frame", s.frame},
                       {"axis", s.axis},
                       {"critic_gradient", s.critic_gradient},
                       {"measured_gradient", s.measured_gradient}});
  }
  return {{"horizon_frames", check.horizon},
          {"truncation_weight", check.truncation_weight},
          {"delta_rad", check.delta_rad},
          {"cosine", check.cosine},
          {"sign_agreement", check.sign_agreement},
          {"slope", check.slope},
          {"q_mean", check.q_mean},
          {"return_mean", check.return_mean},
          {"q_return_correlation", check.q_return_correlation},
          {"units", {{"gradients", "reward units (after reward_scale) per rad"}, {"q", "reward units"}}},
          {"samples", samples}};
}

}  // namespace aorl::rl
