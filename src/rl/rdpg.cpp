// The RDPG learner (the paper's Algorithm 1): collect -> store -> sample -> critic update -> actor update -> target
// update, in that order below. The rest lives beside it: the configuration and its keys in rdpg_config.cpp, the
// supervised parts (the actor pre-training toward a teacher, DAgger, the behaviour-cloning target) in imitation.cpp,
// the training run (log, evaluation, policy_best, checkpoints, stop and resume) in rdpg_run.cpp, the checkpoint and
// policy files in checkpoint.cpp.

#include "aorl/rl/rdpg.hpp"

#include <chrono>
#include <cmath>
#include <optional>

#include <fmt/format.h>

#include "aorl/control/supervisor.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "rdpg_detail.hpp"

namespace aorl::rl {

namespace {

torch::Device parse_device(const std::string& name) {
  try {
    return torch::Device(name);
  } catch (const c10::Error&) {
    fail("rdpg.device '{}' is not a torch device (e.g. cpu, cuda, cuda:1)", name);
  }
}

void clip_gradients(torch::nn::Module& module, double max_norm) {
  if (max_norm > 0.0) torch::nn::utils::clip_grad_norm_(module.parameters(), max_norm);
}

// Copies a [1, H] tensor into rows of a flat array.
void append_row(std::vector<float>& dst, const torch::Tensor& t) {
  auto c = t.to(torch::kCPU).contiguous();
  const float* p = c.data_ptr<float>();
  dst.insert(dst.end(), p, p + c.numel());
}

}  // namespace

LstmState detail::initial_state(const LstmCell& lstm, const SequenceBatch& batch, InitialState mode,
                                const LstmState& stored) {
  const auto N = batch.actions.size(1);
  switch (mode) {
    case InitialState::kZero: return lstm->zero_state(N);
    case InitialState::kStored:
      if (!stored.h.defined()) fail("initial_state = stored, but the replay buffer holds no LSTM states");
      return stored;
    case InitialState::kBurnIn: {
      // Run over the frames before the window without autograd; left padding keeps the state at zero. The result
      // is copied out of inference mode so that it can start a sequence that is differentiated.
      LstmState state;
      {
        torch::InferenceMode inference;
        state = lstm->zero_state(N);
        if (batch.burn_in.size(0) > 0) lstm->forward(batch.burn_in, state, batch.burn_in_keep);
      }
      return {state.h.clone(), state.c.clone()};
    }
  }
  return lstm->zero_state(N);
}

Rdpg::Rdpg(const RdpgConfig& cfg, loop::Environment& environment)
    : config(cfg),
      network(cfg.network(environment)),
      env(environment),
      device(parse_device(cfg.device)),
      streams(cfg.seed),
      replay(network, static_cast<std::size_t>(cfg.replay_capacity)),
      exploration{cfg.sigma0_rad, cfg.exploration_decay},
      noise(streams.stream("exploration")),
      replay_rng(streams.stream("replay")) {
  configure_runtime(config.threads);
  // Networks: initialised from their own stream; targets start equal to them.
  torch::manual_seed(streams.derive("network_init"));
  actor = Actor(network);
  critic = Critic(network);
  target_actor = Actor(network);
  target_critic = Critic(network);
  if (config.residual) {
    // A zero correction: the policy starts as the base controller.
    torch::NoGradGuard no_grad;
    actor->out->weight.zero_();
    actor->out->bias.zero_();
  }
  hard_update(*target_actor, *actor);
  hard_update(*target_critic, *critic);
  const std::vector<torch::nn::Module*> modules{actor.get(), critic.get(), target_actor.get(), target_critic.get()};
  const std::vector<torch::nn::Module*> targets{target_actor.get(), target_critic.get()};
  for (torch::nn::Module* m : modules) m->to(device);
  if (config.residual) set_reference_actor();  // bc_target = "initial_actor": the zero correction
  for (torch::nn::Module* m : targets) {
    for (auto& p : m->parameters()) p.set_requires_grad(false);
  }
  actor_optimizer =
      std::make_unique<torch::optim::Adam>(actor->parameters(), torch::optim::AdamOptions(config.actor_lr));
  critic_optimizer =
      std::make_unique<torch::optim::Adam>(critic->parameters(), torch::optim::AdamOptions(config.critic_lr));
}

// ---------------------------------------------------------------------------------------------------------------
// collect: one episode of the policy (or the teacher) plus exploration noise, stored whole

Rollout Rdpg::collect(std::uint64_t seed, double sigma_rad, bool use_teacher, const Eigen::VectorXd* offset,
                      std::int64_t offset_frame) {
  torch::InferenceMode inference;
  const auto O = network.observation_size;
  const auto A = network.action_size;
  const bool stored = config.initial_state == InitialState::kStored;
  const double limit = network.action_limit;
  const auto T = static_cast<std::int64_t>(env.episode_length());

  Rollout out;
  Episode& e = out.episode;
  e.observations.reserve(static_cast<std::size_t>((T + 1) * O));
  e.actions.reserve(static_cast<std::size_t>(T * A));
  e.rewards.reserve(static_cast<std::size_t>(T));

  Eigen::VectorXd observation = env.reset(seed);
  // With dagger the teacher labels every frame, also while the policy acts (beside it, on the policy's trajectory).
  const bool label = config.dagger && teacher;
  if ((use_teacher || label) && teacher) teacher->reset();
  if (label) e.labels.reserve(static_cast<std::size_t>(T * A));
  Eigen::VectorXd teacher_command(A);
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(A);
  Eigen::VectorXd action(A);
  InputRows row(network);
  auto input = torch::zeros({1, network.input_size()}, torch::kFloat32);
  float* in = input.data_ptr<float>();
  LstmState actor_state = actor->lstm->zero_state(1);
  LstmState critic_state = critic->lstm->zero_state(1);
  double squared = 0.0;
  for (std::int64_t i = 0; i < O; ++i) e.observations.push_back(static_cast<float>(observation[i]));
  std::optional<control::RangeGuard> guard;
  if (config.supervise_lambda_d > 0.0 && !use_teacher) {
    guard.emplace(control::SupervisorConfig{config.supervise_lambda_d,
                                            static_cast<std::size_t>(config.supervise_frames)});
  }

  for (std::int64_t t = 0; t < T; ++t) {
    // The state s_t = (o_t, a_{t-1}, ..., a_{t-k}[, u_{t-1}][, the averages]).
    row.write(observation, in);
    if (stored) {
      append_row(e.actor_h, actor_state.h);
      append_row(e.actor_c, actor_state.c);
      append_row(e.critic_h, critic_state.h);
      append_row(e.critic_c, critic_state.c);
    }
    // The command: policy or teacher (by default the integrator, a_t = g (pi/2) o_t), plus exploration noise.
    if (!use_teacher || stored) {
      auto x = input.to(device);
      auto pi = actor->step(x, actor_state).to(torch::kCPU);
      if (stored) critic_state = critic->lstm->step(x, critic_state);
      const float* p = pi.data_ptr<float>();
      for (std::int64_t i = 0; i < A; ++i) action[i] = p[i];
    }
    const bool supervised = guard && guard->update(observation);
    if (label || (use_teacher && teacher)) teacher->act(observation, previous, teacher_command);
    if (label) {
      for (std::int64_t i = 0; i < A; ++i) e.labels.push_back(static_cast<float>(teacher_command[i]));
    }
    if (use_teacher && teacher) {
      action = teacher_command;
    } else if (use_teacher || supervised) {
      action = config.integrator_gain * units::kRadPerLambdaD * observation.head(A);
    }
    if (supervised) ++out.supervised_frames;
    noise.add(action, sigma_rad);
    if (offset && t == offset_frame) action += *offset;

    const loop::Step& step = env.step(action);
    const bool has_applied = step.applied.size() == A;
    for (std::int64_t i = 0; i < A; ++i) {
      previous[i] = has_applied ? step.applied[i] : std::fmax(-limit, std::fmin(limit, action[i]));
      e.actions.push_back(static_cast<float>(previous[i]));
    }
    row.push(previous);
    observation = step.observation;
    for (std::int64_t i = 0; i < O; ++i) e.observations.push_back(static_cast<float>(observation[i]));
    const double reward = config.reward_scale * step.reward;
    e.rewards.push_back(static_cast<float>(reward));
    out.episode_return += reward;
    squared += step.residual.squaredNorm();
    ++e.length;
    if (step.runaway) {
      out.runaway = true;
      if (config.terminate_on_runaway) {
        e.terminal = true;
        break;
      }
    }
    if (step.done) break;
  }
  if (stored) {
    append_row(e.actor_h, actor_state.h);
    append_row(e.actor_c, actor_state.c);
    append_row(e.critic_h, critic_state.h);
    append_row(e.critic_c, critic_state.c);
  }
  out.rms_lambda_d = e.length > 0 ? std::sqrt(squared / static_cast<double>(e.length)) : 0.0;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// sample: N windows of l frames from the replay, and the LSTM states at their first frames

SequenceBatch Rdpg::sample() {
  const auto burn_in = config.initial_state == InitialState::kBurnIn ? config.burn_in : 0;
  return replay.sample(config.batch_size, config.sequence_length, burn_in, replay_rng, device);
}

Rdpg::WindowStates Rdpg::window_states(const SequenceBatch& batch) {
  const auto mode = config.initial_state;
  // With stored states the target networks start from the online networks' stored states (as in R2D2).
  return {detail::initial_state(actor->lstm, batch, mode, batch.actor_state),
          detail::initial_state(critic->lstm, batch, mode, batch.critic_state),
          detail::initial_state(target_actor->lstm, batch, mode, batch.actor_state),
          detail::initial_state(target_critic->lstm, batch, mode, batch.critic_state)};
}

// ---------------------------------------------------------------------------------------------------------------
// targets, critic loss and actor loss of one training step

Rdpg::Losses Rdpg::losses(const SequenceBatch& batch) {
  const auto l = batch.actions.size(0);
  auto states = window_states(batch);
  const auto inputs = batch.inputs.narrow(0, 0, l);  // x_t, t = s .. s+l-1
  const auto count = batch.mask.sum();
  const auto mean_frames = [&](const torch::Tensor& x) { return (x * batch.mask).sum() / count; };  // in-episode mean
  Losses out;

  // targets: y_t = r_{t+1} + gamma Q'(h_{t+1}, pi'(h_{t+1})); a terminal transition is absorbing at its reward.
  {
    torch::InferenceMode inference;
    auto next_actions = target_actor->forward(batch.inputs, states.target_actor).narrow(0, 1, l);
    auto q_next =
        target_critic->head(target_critic->features(batch.inputs, states.target_critic).narrow(0, 1, l), next_actions);
    auto absorbing = batch.rewards / (1.0 - config.gamma);
    auto bootstrap = q_next * (1.0 - batch.terminal) + absorbing * batch.terminal;
    out.y = batch.rewards + config.gamma * bootstrap;
  }
  out.y = out.y.clone();  // a normal tensor again, outside inference mode

  // critic loss: 1/2 E[(y - Q(h_t, a_t))^2] over the frames inside the episodes.
  auto features = critic->features(inputs, states.critic);
  out.q = critic->head(features, batch.actions);
  out.critic_loss = 0.5 * mean_frames((out.y - out.q).pow(2));

  // actor loss: -E[Q(h_t, pi(h_t))] through the critic's head only (its LSTM features do not depend on a_t).
  auto pi = actor->forward(inputs, states.actor);
  auto q_pi = critic->head(features.detach(), pi);
  out.actor_loss = -mean_frames(q_pi);
  if (config.bc_weight > 0.0) {
    // TD3+BC: -E[Q] / E|Q| + w E[(pi - a_bc)^2] / E[a_bc^2], both scales taken without gradient. A residual actor's
    // reference is the zero correction: its distance is relative to the base's commands b_t, E[b^2], instead.
    auto a_bc = behaviour_command(inputs, batch);
    auto q_scale = mean_frames(q_pi.abs()).detach().clamp_min(1e-12);
    const torch::Tensor scale_of = config.residual ? base_command(inputs) : a_bc;
    auto a_scale = mean_frames(scale_of.pow(2).sum(2, true)).clamp_min(1e-30);
    auto distance = mean_frames((pi - a_bc).pow(2).sum(2, true)) / a_scale;
    out.actor_loss = out.actor_loss / q_scale + config.bc_weight * distance;
    out.bc_distance = distance.detach();
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// critic update -> actor update -> target update

TrainStepStats Rdpg::update(const SequenceBatch& batch, bool update_actor) {
  auto L = losses(batch);
  TrainStepStats stats;
  stats.critic_loss = L.critic_loss.item<double>();
  stats.actor_loss = L.actor_loss.item<double>();
  stats.q_mean = (L.q * batch.mask).sum().item<double>() / batch.mask.sum().item<double>();
  if (L.bc_distance.defined()) stats.bc_distance = L.bc_distance.item<double>();
  if (!std::isfinite(stats.critic_loss) || !std::isfinite(stats.actor_loss)) {
    fail("non-finite loss (critic {}, actor {}) at training step {} (episode {}); training stopped before the "
         "update",
         stats.critic_loss, stats.actor_loss, counters.train_steps, counters.episode);
  }

  // The actor's gradient, taken first: both gradients come from the same critic, as in Algorithm 1.
  std::vector<torch::Tensor> actor_gradients;
  if (update_actor) actor_gradients = torch::autograd::grad({L.actor_loss}, actor->parameters());

  // critic update
  critic_optimizer->zero_grad();
  L.critic_loss.backward();
  clip_gradients(*critic, config.max_grad_norm);
  critic_optimizer->step();

  // actor update
  if (update_actor) {
    auto params = actor->parameters();
    for (std::size_t i = 0; i < params.size(); ++i) params[i].mutable_grad() = actor_gradients[i];
    clip_gradients(*actor, config.max_grad_norm);
    actor_optimizer->step();
  }

  // target update
  soft_update(*target_actor, *actor, config.tau);
  soft_update(*target_critic, *critic, config.tau);
  return stats;
}

bool Rdpg::actor_learns_at(std::int64_t train_step) const { return train_step >= config.critic_warmup_steps; }

// ---------------------------------------------------------------------------------------------------------------
// One outer iteration of Algorithm 1: collect -> store -> (after the warm-up) train steps

EpisodeLog Rdpg::train_episode(const std::function<bool()>& stop_requested) {
  const auto start = std::chrono::steady_clock::now();
  // A run stopped during its pre-training resumes with the learning from the episode it had collected (the last row
  // of the log); otherwise a new episode is collected first.
  const bool collected = counters.learning_pending;
  const auto k = collected ? counters.episode - 1 : counters.episode;
  EpisodeLog row;
  if (collected) {
    row = log.back();
    log.pop_back();
    counters.learning_pending = false;
  }
  row.episode = k;

  // A fresh run starts the actor from init_policy, if set (a resumed one has it in its checkpoint already).
  if (counters.episode == 0 && !counters.pretrained && !config.init_policy.empty()) {
    start_from_policy(config.init_policy);
  }

  // collect
  const bool use_teacher = k < config.integrator_episodes;
  const bool pretraining = config.pretrain_steps > 0 && !counters.pretrained;
  if (config.teacher != Teacher::kIntegrator && !teacher && (use_teacher || pretraining)) {
    fail("rdpg.teacher = \"{}\": no such controller was handed to the learner (aorl train fits it on the simulated "
         "scenario)",
         to_string(config.teacher));
  }
  if (!collected) {
    row.collector = use_teacher ? (teacher ? teacher->name() : "integrator") : "policy";
    row.sigma_rad = exploration.sigma(k);
    auto rollout = collect(streams.derive("episode", static_cast<std::uint64_t>(k)), row.sigma_rad, use_teacher);
    row.length = rollout.episode.length;
    row.runaway = rollout.runaway;
    row.supervised_frames = rollout.supervised_frames;
    row.rms_lambda_d = rollout.rms_lambda_d;
    row.episode_return = rollout.episode_return;
    if (rollout.episode.length > 0) replay.add(std::move(rollout.episode));
    counters.iterations += row.length;
    counters.episode += 1;
  }

  const bool warm = counters.episode >= config.warmup_episodes;

  // a stop during the supervised steps below leaves this episode's learning for the resumed run
  // (counters.learning_pending)
  const auto pending = [&] {
    counters.learning_pending = true;
    counters.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    log.push_back(row);
    return row;
  };

  // pre-train the actor to behave like the teacher (the integrator unless set), once, on the warm-up data
  if (warm && pretraining && !pretrain_actor(stop_requested)) return pending();

  // dagger: supervised steps toward the teacher's labels, on the policy's episodes too
  if (warm && config.dagger) {
    const auto mse = supervised_steps(config.train_steps_per_episode, config.effective_dagger_lr(), "DAgger round",
                                      stop_requested);
    if (!mse) return pending();
    row.actor_loss = *mse;
    counters.dagger_steps += config.train_steps_per_episode;
  }

  // train: critic, actor and targets on sampled windows
  if (warm && !config.dagger) {
    double critic_loss = 0.0, actor_loss = 0.0, q_mean = 0.0, bc_distance = 0.0;
    for (std::int64_t j = 0; j < config.train_steps_per_episode; ++j) {
      const auto stats = update(sample(), actor_learns_at(counters.train_steps));
      counters.train_steps += 1;
      critic_loss += stats.critic_loss;
      actor_loss += stats.actor_loss;
      q_mean += stats.q_mean;
      bc_distance += stats.bc_distance;
    }
    const double n = std::max<double>(1.0, static_cast<double>(config.train_steps_per_episode));
    row.critic_loss = critic_loss / n;
    row.actor_loss = actor_loss / n;
    row.q_mean = q_mean / n;
    if (config.bc_weight > 0.0 && config.train_steps_per_episode > 0) row.bc_distance = bc_distance / n;
  }

  // evaluate (not an actor that is still its random initialization: during the warm-up before any pre-training or
  // training step its RMS says nothing, and it must not become policy_best)
  if (config.eval_every > 0 && counters.episode % config.eval_every == 0 && actor_learned()) {
    const EvaluationRms e = evaluation();
    row.eval_rms_lambda_d = e.rms;
    row.eval_settled_rms_lambda_d = e.rms_settled;
  }

  counters.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  row.iterations = counters.iterations;
  row.train_steps = counters.train_steps;
  row.wall_s = counters.wall_s;
  log.push_back(row);
  return row;
}

}  // namespace aorl::rl
