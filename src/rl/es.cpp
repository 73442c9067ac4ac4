#include "aorl/rl/es.hpp"

#include <cmath>

#include "aorl/core/error.hpp"

namespace aorl::rl {

std::string to_string(EsLayers layers) {
  switch (layers) {
    case EsLayers::kOutput: return "output";
    case EsLayers::kHead: return "head";
    case EsLayers::kAll: return "all";
  }
  return "?";
}

EsLayers parse_es_layers(const std::string& name, const std::string& where) {
  for (const auto layers : {EsLayers::kOutput, EsLayers::kHead, EsLayers::kAll}) {
    if (name == to_string(layers)) return layers;
  }
  fail("{} = '{}': expected output, head or all", where, name);
}

void EsConfig::validate() const {
  if (pairs < 1) fail("es.pairs = {}: must be at least 1", pairs);
  if (!(sigma > 0.0) || !std::isfinite(sigma)) fail("es.sigma = {}: must be positive", sigma);
  if (!(learning_rate > 0.0) || !std::isfinite(learning_rate)) {
    fail("es.learning_rate = {}: must be positive", learning_rate);
  }
  if (episodes < 1) fail("es.episodes = {}: must be at least 1", episodes);
  if (eval_episodes < 1) fail("es.eval_episodes = {}: must be at least 1", eval_episodes);
}

EsTuner::EsTuner(RlPolicy& policy, loop::Environment& env, EsConfig config)
    : policy_(policy),
      env_(env),
      config_(config),
      streams_(config.seed),
      directions_(streams_.stream("es_directions")) {
  config_.validate();
  Actor& actor = policy_.actor();
  switch (config_.layers) {
    case EsLayers::kOutput: parameters_ = actor->out->parameters(); break;
    case EsLayers::kHead:
      parameters_ = actor->fc->parameters();
      for (const auto& p : actor->out->parameters()) parameters_.push_back(p);
      break;
    case EsLayers::kAll: parameters_ = actor->parameters(); break;
  }
  // the skip path feeds the output's pre-activation too: part of the output layer
  if (actor->skip && config_.layers != EsLayers::kAll) parameters_.push_back(actor->skip->weight);
  std::vector<torch::Tensor> flat;
  for (const auto& p : parameters_) flat.push_back(p.detach().to(torch::kCPU, torch::kFloat64).flatten());
  theta_ = torch::cat(flat).set_requires_grad(true);
  optimizer_ = std::make_unique<torch::optim::Adam>(std::vector<torch::Tensor>{theta_},
                                                    torch::optim::AdamOptions(config_.learning_rate));
  for (int i = 0; i < config_.eval_episodes; ++i) {
    validation_seeds_.push_back(streams_.derive("es_validation", static_cast<std::uint64_t>(i)));
  }
}

void EsTuner::write_parameters(const torch::Tensor& theta) {
  torch::NoGradGuard no_grad;
  std::int64_t offset = 0;
  for (auto& p : parameters_) {
    const auto n = p.numel();
    p.copy_(theta.slice(0, offset, offset + n).view_as(p));
    offset += n;
  }
}

double EsTuner::fitness(const torch::Tensor& theta, const std::vector<std::uint64_t>& seeds) {
  write_parameters(theta);
  const double rms = evaluate(env_, policy_, seeds, 0).rms;
  return rms * rms;
}

EsIteration EsTuner::step() {
  const auto d = theta_.numel();
  std::vector<std::uint64_t> seeds;
  for (int e = 0; e < config_.episodes; ++e) {
    seeds.push_back(streams_.derive("es_episode", static_cast<std::uint64_t>(iteration_ * config_.episodes + e)));
  }
  const torch::Tensor theta = theta_.detach().clone();
  torch::Tensor eps = torch::empty({config_.pairs, d}, torch::kFloat64);
  double* e = eps.data_ptr<double>();
  for (std::int64_t i = 0; i < config_.pairs * d; ++i) e[i] = standard_normal(directions_);

  std::vector<double> differences(static_cast<std::size_t>(config_.pairs));
  double sum = 0.0;
  for (int i = 0; i < config_.pairs; ++i) {
    const double plus = fitness(theta + config_.sigma * eps[i], seeds);
    const double minus = fitness(theta - config_.sigma * eps[i], seeds);
    differences[static_cast<std::size_t>(i)] = plus - minus;
    sum += plus + minus;
  }
  const double mean = sum / (2.0 * config_.pairs);
  if (!std::isfinite(mean)) fail("es: the residual is not finite at iteration {}", iteration_);
  torch::Tensor weights = torch::from_blob(differences.data(), {config_.pairs}, torch::kFloat64).clone();
  const torch::Tensor gradient = torch::matmul(weights, eps) / (2.0 * config_.pairs * config_.sigma * mean);

  optimizer_->zero_grad();
  theta_.mutable_grad() = gradient;
  optimizer_->step();
  write_parameters(theta_.detach());
  ++iteration_;

  EsIteration r;
  r.iteration = iteration_;
  r.rms = std::sqrt(mean);
  r.step_norm = (theta_.detach() - theta).norm().item<double>();
  return r;
}

double EsTuner::validate() {
  // (the actor holds theta: step() writes it back after its candidates)
  return evaluate(env_, policy_, validation_seeds_, 0).rms;
}

}  // namespace aorl::rl
