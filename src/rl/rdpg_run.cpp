// The training run around the learner: the log and its CSV, noise-free evaluation, policy_best, checkpoints, stop
// requests and resumption (Rdpg::train), and torch's runtime settings.

#include <chrono>
#include <filesystem>
#include <fstream>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "aorl/core/error.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg.hpp"

namespace aorl::rl {

void configure_runtime(int threads) {
#if defined(__GLIBC__)
  // Keep tensor buffers mapped: returning them to the OS made every step page-fault.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
  if (threads > 0 && torch::get_num_threads() != threads) torch::set_num_threads(threads);
}

std::string episode_log_header() {
  return "episode,iterations,train_steps,collector,sigma_rad,length,runaway,rms_lambda_d,return,critic_loss,"
         "actor_loss,q_mean,eval_rms_lambda_d,eval_settled_rms_lambda_d,supervised_frames,bc_distance,wall_s";
}

const EpisodeLog* best_evaluated(const std::vector<EpisodeLog>& log, std::int64_t since_episode) {
  const EpisodeLog* best = nullptr;
  for (const auto& r : log) {
    if (r.episode < since_episode || r.eval_rms_lambda_d < 0.0) continue;
    if (best == nullptr || r.eval_rms_lambda_d < best->eval_rms_lambda_d) best = &r;
  }
  return best;
}

const EpisodeLog* first_evaluated_below(const std::vector<EpisodeLog>& log, double target_lambda_d, bool settled,
                                        std::int64_t since_episode) {
  for (const auto& r : log) {
    const double rms = settled ? r.eval_settled_rms_lambda_d : r.eval_rms_lambda_d;
    if (r.episode >= since_episode && rms >= 0.0 && rms < target_lambda_d) return &r;
  }
  return nullptr;
}

std::string episode_log_row(const EpisodeLog& r) {
  // Shortest round-trip form of every number, so that the log restored from a checkpoint is exact.
  return fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}", r.episode, r.iterations, r.train_steps,
                     r.collector, r.sigma_rad, r.length, r.runaway ? 1 : 0, r.rms_lambda_d, r.episode_return,
                     r.critic_loss, r.actor_loss, r.q_mean, r.eval_rms_lambda_d, r.eval_settled_rms_lambda_d,
                     r.supervised_frames, r.bc_distance, r.wall_s);
}

bool Rdpg::actor_learned() const {
  // A residual actor starts as the base controller: a policy worth evaluating and writing from the first frame.
  return config.residual || counters.pretrained || counters.train_steps > 0 || counters.dagger_steps > 0;
}

std::vector<std::uint64_t> Rdpg::eval_seeds() const {
  std::vector<std::uint64_t> seeds;
  for (std::int64_t i = 0; i < config.eval_episodes; ++i) {
    seeds.push_back(streams.derive("evaluation", static_cast<std::uint64_t>(i)));
  }
  return seeds;
}

double Rdpg::evaluate() { return evaluation().rms; }

EvaluationRms Rdpg::evaluation() {
  RlPolicy policy(actor);
  return rl::evaluate(env, policy, eval_seeds(), static_cast<std::size_t>(config.eval_settle_frames));
}

std::filesystem::path TrainOptions::checkpoint() const {
  return output_dir.empty() ? std::filesystem::path{} : output_dir / "checkpoint.pt";
}

bool TrainOptions::resumes() const { return resume && !output_dir.empty() && std::filesystem::exists(checkpoint()); }

void Rdpg::restart_best(const std::filesystem::path& dir) {
  counters.best_since_episode = counters.episode;
  const auto best = dir / "policy_best";
  if (!std::filesystem::exists(best)) return;
  const auto kept = dir / fmt::format("policy_best_to_episode_{}", counters.episode);
  std::filesystem::remove_all(kept);
  std::filesystem::rename(best, kept);
  spdlog::info("rdpg: another environment than the checkpoint's: policy_best starts again at episode {} (the earlier "
               "one is in {})",
               counters.episode, kept.string());
}

bool Rdpg::train(const TrainOptions& options) {
  const auto& dir = options.output_dir;
  const auto checkpoint = options.checkpoint();
  std::ofstream csv;
  if (!dir.empty()) {
    std::filesystem::create_directories(dir);
    if (options.resumes()) {
      load_checkpoint(checkpoint);
      spdlog::info("rdpg: resumed from {} at episode {}", checkpoint.string(), counters.episode);
      if (options.environment_changed) restart_best(dir);
    }
    std::ofstream(dir / "rdpg.toml") << config.to_toml();
    // The log is rewritten from the checkpoint's copy, so rows after the last checkpoint are not duplicated.
    csv.open(dir / "train_log.csv");
    if (!csv) fail("cannot write {}", (dir / "train_log.csv").string());
    csv << episode_log_header() << '\n';
    // (not the row of an episode whose learning is pending: it is written when that is done)
    const std::size_t learned = log.size() - (counters.learning_pending ? 1 : 0);
    for (std::size_t i = 0; i < learned; ++i) csv << episode_log_row(log[i]) << '\n';
    csv.flush();
  }

  // The policy of the lowest evaluation RMS so far is kept beside the final one (training can drift off a good
  // policy); the best is recomputed from the log, so a resumed run continues the same comparison.
  const EpisodeLog* best_so_far = best_evaluated(log, counters.best_since_episode);
  double best_eval = best_so_far != nullptr ? best_so_far->eval_rms_lambda_d : -1.0;

  bool completed = true;
  while (counters.episode < config.episodes || counters.learning_pending) {
    EpisodeLog row;
    try {
      row = train_episode(options.stop_requested);
    } catch (const Error& e) {
      if (checkpoint.empty()) throw;
      fail("{}; the last good checkpoint is {}", e.what(), checkpoint.string());
    }
    if (counters.learning_pending) {  // stopped during the pre-training or a DAgger round
      completed = false;
      break;
    }
    spdlog::debug("rdpg: episode {} ({} frames, {}) rms {:.4g} lambda/D{}, critic loss {:.3g}, Q {:.3g}", row.episode,
                 row.iterations, row.collector, row.rms_lambda_d,
                 row.eval_rms_lambda_d >= 0.0 ? fmt::format(", eval {:.4g}", row.eval_rms_lambda_d) : std::string{},
                 row.critic_loss, row.q_mean);
    if (csv.is_open()) csv << episode_log_row(row) << '\n' << std::flush;
    if (options.on_episode) options.on_episode(row);
    if (!dir.empty() && row.eval_rms_lambda_d >= 0.0 && (best_eval < 0.0 || row.eval_rms_lambda_d < best_eval)) {
      best_eval = row.eval_rms_lambda_d;
      save_policy(dir / "policy_best");
    }
    if (!checkpoint.empty() && config.checkpoint_every > 0 && counters.episode % config.checkpoint_every == 0) {
      save_checkpoint(checkpoint);
    }
    if (options.stop_requested && options.stop_requested() && counters.episode < config.episodes) {
      spdlog::info("rdpg: stopped at episode {} on request", counters.episode);
      completed = false;
      break;
    }
  }
  if (!dir.empty()) {
    save_checkpoint(checkpoint);
    if (actor_learned()) {
      save_policy(dir / "policy");
    } else {
      spdlog::info("rdpg: the actor has learned nothing yet: no policy written ({} resumes)",
                   checkpoint.string());
    }
  }
  return completed;
}

}  // namespace aorl::rl
