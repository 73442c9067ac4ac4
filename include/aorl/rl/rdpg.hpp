#pragma once
// The Recurrent Deterministic Policy Gradient learner of the paper (Algorithm 1, after Heess et al. 2015).
//
// Outer loop, one iteration per episode k:
//   collect   run one episode with a_t = pi(s_t) + N(0, sigma_k) (or an integrator + noise), store it whole
//   train     (after the warm-up) train_steps_per_episode steps, each on N windows of l frames:
//               targets  y_t = r_{t+1} + gamma Q'(h_{t+1}, pi'(h_{t+1}))          (target networks, no gradient)
//               critic   minimise 1/2 E[(y_t - Q(h_t, a_t))^2]                     (truncated BPTT over l)
//               actor    maximise E[Q(h_t, pi(h_t))], the gradient reaching the actor only through the critic
//               targets  theta' <- tau theta + (1 - tau) theta'  after every step
// The defaults of RdpgConfig are the paper's (Table 2 and section 3.1.1); RdpgConfig::stabilised() enables the
// stabilisers described in docs/rl.md.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <torch/torch.h>

#include "aorl/control/controller.hpp"
#include "aorl/core/random.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/rl/exploration.hpp"
#include "aorl/rl/networks.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/replay.hpp"

namespace aorl::rl {


/// How the LSTM state at the first frame of a sampled window is obtained.
enum class InitialState {
  kZero,    ///< Zero, as if the episode started at the window (cheapest; biased for windows inside an episode).
  kStored,  ///< The states the actor and the critic had there while the episode was collected (stale later on).
  kBurnIn,  ///< Each network runs, without gradient, over up to `burn_in` frames before the window (default).
};

/// "zero", "stored" or "burn_in".
std::string to_string(InitialState mode);
/// Inverse of to_string; throws aorl::Error naming the accepted values.
InitialState parse_initial_state(std::string_view name);

/// The controller that collects the first integrator_episodes episodes and that the actor pre-training fits.
enum class Teacher {
  kIntegrator,  ///< a_t = g (pi/2) o_t of integrator_gain (the paper's).
  kPredictive,  ///< The linear predictive controller (control::PredictiveController), handed in as Rdpg::teacher.
};

/// "integrator" or "predictive".
std::string to_string(Teacher teacher);
/// Inverse of to_string; throws aorl::Error naming the accepted values.
Teacher parse_teacher(std::string_view name);

/// What rdpg.bc_weight's behaviour-cloning term pulls the actor toward.
enum class BcTarget {
  kIntegrator,    ///< a_t = g (pi/2) o_t of integrator_gain.
  kInitialActor,  ///< The actor as RL started: after its pre-training, or init_policy (Rdpg::reference_actor).
};

/// "integrator" or "initial_actor".
std::string to_string(BcTarget target);
/// Inverse of to_string; throws aorl::Error naming the accepted values.
BcTarget parse_bc_target(std::string_view name);

/// Every hyper-parameter of the learner. Defaults are the paper's unless a line says otherwise.
struct RdpgConfig {
  // Networks (section 3.1.1).
  std::int64_t lstm_size = 64;     ///< LSTM units of the actor and the critic.
  std::int64_t hidden_size = 64;   ///< Units of their fully connected layer.
  GateActivation gate_activation = GateActivation::kHardSigmoidKeras;  ///< LSTM recurrent gate activation.
  double output_init = 0.0;        ///< U(+-this) init of the output layers; 0 = Keras default (the paper's).
  double observation_scale = 1.0;  ///< Networks read o_t / this (lambda/D); 1 = as is (the paper's).
  double action_scale = 1.0;       ///< Networks read actions / this (rad RMS); 1 = as is (the paper's).
  /// k past commands in the state, s_t = (o_t, a_{t-1}, ..., a_{t-k}) (NetworkConfig::command_history); 1 = the
  /// paper's (o_t, a_{t-1}). Not in the paper.
  std::int64_t command_history = 1;
  /// The sum of the commands since the episode start in the state too (NetworkConfig::command_integral): with it the
  /// networks see the corrector's commanded position, so the disturbance (o_t plus the correction in place) is a
  /// linear function of their inputs. false = the paper's state. Not in the paper.
  bool command_integral = false;
  /// Time constants (frames) of the long-memory inputs (NetworkConfig::input_memory): the averages of o_t and u_{t-1}
  /// over each, e.g. [10, 100, 1000]. Needs command_integral. Empty (the default) = the paper's state. Not in the
  /// paper.
  std::vector<std::int64_t> input_memory;

  // Optimisation (Table 2).
  double actor_lr = 1e-5;          ///< Adam learning rate of the actor.
  double critic_lr = 1e-3;         ///< Adam learning rate of the critic.
  double tau = 1e-3;               ///< Soft target update rate, after every training step.
  double gamma = 0.99;             ///< Discount factor.
  std::int64_t batch_size = 64;    ///< N, windows per training step.
  std::int64_t sequence_length = 50;  ///< l, frames per window (truncated BPTT length).
  double max_grad_norm = 0.0;      ///< Clip each network's gradient to this global norm; 0 = no clipping (paper).

  /// Behaviour cloning toward the integrator (TD3+BC, Fujimoto and Gu 2021, with the integrator
  /// a_t = g (pi/2) o_t of integrator_gain as the behaviour): the actor minimises
  /// -E[Q(h, pi(h))] / E[|Q|] + bc_weight E[(pi(h) - a_int)^2] / E[a_int^2] (both normalisations detached), so the
  /// policy departs from the integrator only where the critic's advantage outweighs the distance. 0 = off (the paper's
  /// -E[Q]). Not in the paper.
  double bc_weight = 0.0;
  /// The behaviour of that term: "integrator" (above) or "initial_actor", a frozen copy of the actor as RL started
  /// (after pretrain_steps, e.g. on a predictive teacher, or init_policy) in place of a_int, so that fine-tuning stays
  /// near the policy it started from. Not in the paper.
  BcTarget bc_target = BcTarget::kIntegrator;

  // Episodes.
  std::int64_t episodes = 200;     ///< Episodes to collect in total (training stops after the last one). Not in paper.
  std::int64_t warmup_episodes = 5;   ///< Episodes collected before the first training step.
  std::int64_t train_steps_per_episode = 500;  ///< Training steps after each episode.
  std::int64_t replay_capacity = 2000;  ///< Episodes kept in the replay buffer (oldest dropped). Not in the paper.

  // Exploration (eq. 10).
  double sigma0_rad = 0.3;         ///< Initial exploration noise sigma_0, rad RMS.
  double exploration_decay = 0.005;  ///< zeta: sigma_k = sigma_0 / (1 + zeta k).

  // LSTM state at the start of a sampled window (the paper's h_t is the whole history since the episode start).
  InitialState initial_state = InitialState::kBurnIn;  ///< See InitialState.
  std::int64_t burn_in = 50;       ///< Frames of burn-in before each window (kBurnIn only).

  // Stabilisers (all off by default; see docs/rl.md and RdpgConfig::stabilised()).
  double reward_scale = 1.0;       ///< Rewards are multiplied by this before they are stored.
  bool terminate_on_runaway = false;  ///< End an episode when the environment reports runaway; the last state is
                                      ///< then absorbing with its reward forever: y = r / (1 - gamma).
  std::int64_t pretrain_steps = 0;    ///< Supervised steps after the warm-up that fit the actor to the integrator
                                      ///< a_t = g (pi/2) o_t (0 = no pre-training, the paper's default).
  double pretrain_lr = 1e-3;          ///< Adam learning rate of the actor pre-training.
  /// Start the actor (and its target) from this policy (a policy directory or its policy.pt, of the same
  /// architecture) instead of the integrator pre-training: e.g. a policy trained in simulation, fine-tuned on a
  /// bench. The critic starts afresh. "" = off (the paper's).
  std::string init_policy;
  double integrator_gain = 0.3;       ///< Loop gain g of the integrator used for pre-training and collection.
  std::int64_t integrator_episodes = 0;  ///< The first this many episodes are collected by the teacher (the
                                         ///< integrator by default) plus exploration noise instead of the policy
                                         ///< (0 = never, the paper's).
  /// Who collects the integrator_episodes and whom pre-training fits. With "predictive" the pre-training fits the
  /// stored commands of those episodes (the teacher's plus the zero-mean exploration noise, whose least-squares fit
  /// is the teacher's command), so integrator_episodes must cover the warm-up; the caller fits the controller
  /// (aorl train: on an identification run of the simulated scenario) and hands it in as Rdpg::teacher. Not in the
  /// paper, which pre-trains on the integrator.
  Teacher teacher = Teacher::kIntegrator;
  std::int64_t teacher_history = 64;  ///< Past frames of the predictive teacher's predictor (PredictorOptions).
  /// The predictive teacher has startup predictors (PredictorOptions::startup: shorter predictors while fewer than
  /// teacher_history frames have been seen since the episode start); false = the missing frames read as the mean.
  bool teacher_startup = false;
  /// Time constants (frames) of exponential averages of the whole past the predictive teacher uses beside its
  /// teacher_history past values (PredictorOptions::average_frames); empty = none. Not in the paper.
  std::vector<std::int64_t> teacher_averages;
  /// Seconds of the identification run the predictive teacher is fitted on; 0 = the longest of 20 s, 8192 frames and
  /// 60 frames per frame of teacher_history or of the longest teacher_averages (as `aorl simulate --controller
  /// predictive`; 60 s for 1000 frames at 1 kHz, where 20 s left the teacher 1.3 points worse).
  double teacher_id_seconds = 0.0;
  /// DAgger (Ross et al. 2011) in place of RL: every episode stores the predictive teacher's command at each of its
  /// frames (Episode::labels; after the teacher's episodes, the teacher runs beside the acting policy on the policy's
  /// own trajectory), the pre-training fits those labels, and from the end of the warm-up on each episode is followed
  /// by train_steps_per_episode supervised steps on the replay's episodes (a fresh Adam of dagger_lr each time)
  /// instead of RL steps: the actor learns the teacher's answer on the states it visits itself, not only on the
  /// teacher's. Needs teacher = "predictive". false = RL (the paper's). Not in the paper.
  bool dagger = false;
  /// Adam learning rate of the DAgger rounds; 0 = pretrain_lr. Measured: rounds at 1e-3 after a pre-training at 1e-3
  /// jumped about, at 1e-4 they rose steadily (benchmarks/RESULTS.md).
  double dagger_lr = 0.0;
  double effective_dagger_lr() const { return dagger_lr > 0.0 ? dagger_lr : pretrain_lr; }
  /// Residual control (control::ResidualEnvironment): the actor's action is a correction added to the command of a base
  /// controller, the teacher (the integrator at integrator_gain, or the predictive controller), and its state holds
  /// the base's command after o_t. The actor's output layer starts at zero, so that the policy starts as the base
  /// itself and RL learns what to add to it. The caller wraps the environment and sets Rdpg::base; the policies
  /// written carry the base (RlPolicy). Needs integrator_episodes = 0, pretrain_steps = 0 and dagger = false (the
  /// base takes their place). false = the paper's (the actor's action is the command). Not in the paper.
  bool residual = false;
  std::int64_t critic_warmup_steps = 0;  ///< Training steps that update only the critic before the actor learns.
  /// Supervised collection: while some |o_j| exceeds this (lambda/D) the integrator (integrator_gain) plus the
  /// exploration noise drives, until supervise_frames frames in range (control::RangeGuard); the policy still steps
  /// its memory every frame and the data are stored as collected. 0 = off (the paper's). Evaluation is never
  /// supervised.
  double supervise_lambda_d = 0.0;
  std::int64_t supervise_frames = 10;  ///< In-range frames before the policy drives again.

  // Evaluation and bookkeeping (not in the paper).
  std::int64_t eval_every = 0;     ///< Run noise-free evaluation episodes every this many episodes; 0 = never.
  std::int64_t eval_episodes = 1;  ///< Evaluation episodes each time (fixed seeds, the same every time).
  /// The settled evaluation RMS leaves out these first frames of each evaluation episode (the start from a flat
  /// corrector and an empty controller memory, which dominates a 500-frame RMS of a good controller).
  std::int64_t eval_settle_frames = 50;
  std::int64_t checkpoint_every = 10;  ///< Write a checkpoint every this many episodes (and at the end); 0 = end.
  std::uint64_t seed = 1;          ///< Seeds network initialisation, exploration, replay sampling and episodes.
  int threads = 1;                 ///< torch::set_num_threads; 1 gives bit-identical reruns and is fastest here.
  std::string device = "cpu";      ///< torch::Device of the networks ("cpu", "cuda", "cuda:1").

  /// The paper's configuration (the defaults).
  static RdpgConfig paper();
  /// The paper's hyper-parameters plus the stabilisers that make learning reliable here (docs/rl.md).
  static RdpgConfig stabilised();
  /// A preset by name: "paper" or "stabilised"; throws aorl::Error otherwise.
  static RdpgConfig preset(std::string_view name);

  /// Throws aorl::Error naming the first out-of-range field.
  void validate() const;

  /// The network architecture for an environment.
  NetworkConfig network(const loop::Environment& env) const;

  /// Every field as "key = value" TOML lines (the resolved configuration written beside results).
  std::string to_toml() const;
};

/// Sets the field `key` (named as in RdpgConfig::to_toml) from a TOML value, e.g. ("actor_lr", "1e-4"),
/// ("initial_state", "\"stored\""); a bare word is taken as a string. Throws aorl::Error naming the key on an
/// unknown key, a wrong type or an out-of-range value.
void set_rdpg_key(RdpgConfig& config, const std::string& key, const std::string& value);

/// Applies "key=value" overrides (each as set_rdpg_key) in order, then validates the result once, so that keys which
/// depend on each other (command_integral and input_memory, say) may come in any order; returns the keys set. On an
/// error `config` is unchanged.
std::vector<std::string> apply_rdpg_overrides(RdpgConfig& config, const std::vector<std::string>& overrides);

/// Applies the [rdpg] table of a TOML document (e.g. config::Scenario::extra_toml), if it has one, then `overrides`
/// (as apply_rdpg_overrides) on top; `source` names the document in errors. Validated once after all keys of both
/// are set, so a key of the table may depend on an override and the other way round. Returns the keys set.
std::vector<std::string> apply_rdpg_table(RdpgConfig& config, const std::string& toml_text, const std::string& source,
                                          const std::vector<std::string>& overrides = {});

/// Checks a configuration as RdpgConfig::to_toml writes it (e.g. the header of a checkpoint written before some keys
/// were removed) for the removed keys (docs/rl.md): each may hold only its old default, at which the learner did what
/// it does now. Throws aorl::Error naming `source`, the key and its value otherwise, or if the text is not TOML.
/// (set_rdpg_key, apply_rdpg_overrides and apply_rdpg_table accept and ignore these keys on the same terms.)
void check_retired_rdpg_keys(const std::string& config_toml, const std::string& source);

/// Sets torch's intra-op threads and glibc's malloc thresholds (keeps tensor buffers mapped: page faults made steps
/// 1.3-1.8x slower). Called by the learner and the policy loader; harmless to call again.
void configure_runtime(int threads);

/// What one training step measured.
struct TrainStepStats {
  double critic_loss = 0.0;  ///< 1/2 mean (y - Q)^2.
  double actor_loss = 0.0;   ///< -mean Q(h, pi(h)).
  double q_mean = 0.0;       ///< mean Q(h_t, a_t).
  double bc_distance = -1.0; ///< Losses::bc_distance; -1 without the cloning term (bc_weight = 0).
};

/// One row of the training log, per collected episode.
struct EpisodeLog {
  std::int64_t episode = 0;      ///< k, 0-based.
  std::int64_t iterations = 0;   ///< Environment frames collected so far, this episode included.
  std::int64_t train_steps = 0;  ///< Training steps done so far.
  std::string collector;         ///< "policy" or "integrator".
  double sigma_rad = 0.0;        ///< Exploration noise of this episode.
  std::int64_t length = 0;       ///< Frames of this episode (shorter than the episode length after a runaway).
  bool runaway = false;          ///< The environment reported runaway during this episode.
  double rms_lambda_d = 0.0;     ///< Residual RMS sqrt(<|r|^2>) over the episode's frames, lambda/D.
  double episode_return = 0.0;   ///< Sum of the (scaled) rewards.
  double critic_loss = 0.0;      ///< Mean over this episode's training steps (0 if none).
  double actor_loss = 0.0;       ///< Mean over this episode's training steps (with dagger: the supervised MSE).
  double q_mean = 0.0;           ///< Mean over this episode's training steps.
  double eval_rms_lambda_d = -1.0;  ///< Noise-free evaluation RMS, lambda/D; negative when not evaluated.
  double eval_settled_rms_lambda_d = -1.0;  ///< The same after the first eval_settle_frames of each episode.
  double wall_s = 0.0;           ///< Wall time since the start of training (resumed runs continue the count).
  std::int64_t supervised_frames = 0;  ///< Frames of this episode driven by the integrator (supervise_lambda_d).
  /// Mean over this episode's training steps of the actor's normalised distance to the integrator (bc_weight's term,
  /// Losses::bc_distance); -1 without that term or without training steps.
  double bc_distance = -1.0;
};

/// CSV header and row of EpisodeLog.
std::string episode_log_header();
std::string episode_log_row(const EpisodeLog& log);

/// The episode of the lowest evaluation RMS in `log` (the first of equal ones) among episodes from `since_episode` on;
/// nullptr if none was evaluated.
const EpisodeLog* best_evaluated(const std::vector<EpisodeLog>& log, std::int64_t since_episode = 0);

/// The first episode in `log` from `since_episode` on whose evaluation RMS (the settled one if `settled`) is below
/// `target_lambda_d` (strictly: a residual actor at its zero correction equals its base and beats nothing); nullptr
/// if none. (The milestones of summary.json: after a resume with another scenario the
/// earlier evaluations were against another reference.)
const EpisodeLog* first_evaluated_below(const std::vector<EpisodeLog>& log, double target_lambda_d, bool settled,
                                        std::int64_t since_episode = 0);

/// Where and how train() writes its files.
struct TrainOptions {
  /// checkpoint.pt, policy/ (final), policy_best/ (lowest evaluation RMS so far), train_log.csv, rdpg.toml; empty =
  /// write nothing.
  std::filesystem::path output_dir;
  bool resume = false;               ///< Continue from output_dir/checkpoint.pt when it exists.
  std::function<void(const EpisodeLog&)> on_episode;  ///< Called after every episode.
  /// Polled after every episode and every pre-training step (e.g. a flag set by SIGINT/SIGTERM): true ends training
  /// there as at the end, with the checkpoint and the policy written, so that `resume` continues exactly (a
  /// pre-training that was stopped starts again from its beginning).
  std::function<bool()> stop_requested;
  /// The resumed run's environment is not the checkpoint's (e.g. another scenario): its evaluations are not comparable
  /// with the earlier ones, so policy_best starts again from the resumed episode and the earlier best is moved to
  /// output_dir/policy_best_to_episode_K.
  bool environment_changed = false;

  /// output_dir/checkpoint.pt, or empty when output_dir is.
  std::filesystem::path checkpoint() const;
  /// Whether train() continues from the checkpoint: `resume` is set and the file exists.
  bool resumes() const;
};

/// A collected episode and what it measured.
struct Rollout {
  Episode episode;              ///< For the replay buffer.
  double rms_lambda_d = 0.0;    ///< Residual RMS over frames 1 .. T, lambda/D.
  double episode_return = 0.0;  ///< Sum of the stored (scaled) rewards.
  bool runaway = false;         ///< The environment reported runaway.
  std::int64_t supervised_frames = 0;  ///< Frames driven by the integrator under supervise_lambda_d.
};

/// Counters that a checkpoint restores.
struct RdpgCounters {
  std::int64_t episode = 0;      ///< Episodes collected (the next episode's index).
  std::int64_t iterations = 0;   ///< Environment frames collected.
  std::int64_t train_steps = 0;  ///< Training (RL) steps done.
  bool pretrained = false;       ///< The actor pre-training has run (or the actor started from init_policy).
  /// The last collected episode's learning (pre-training, training steps, evaluation) is still to do: training was
  /// stopped during that pre-training or DAgger round. Its row is the log's last, not yet in train_log.csv.
  bool learning_pending = false;
  double wall_s = 0.0;           ///< Training wall time so far.
  /// policy_best is the best evaluation from this episode on (TrainOptions::environment_changed); 0 = all.
  std::int64_t best_since_episode = 0;
  std::int64_t dagger_steps = 0;  ///< Supervised steps of the DAgger rounds done.
};

/// The learner. Its parts are public so that tests, the benchmark and the checkpoint code can reach them; the
/// algorithm is in train_episode() and update(), which read top to bottom.
class Rdpg {
 public:
  /// Builds networks, optimizers and buffers for `env` (which must outlive the learner).
  Rdpg(const RdpgConfig& config, loop::Environment& env);

  /// Runs episodes until config.episodes have been collected, writing checkpoints, the log, the final policy and
  /// the best evaluated one (policy_best/, rewritten whenever an evaluation beats every earlier one) into
  /// options.output_dir. Returns false if options.stop_requested ended it earlier (checkpoint and policy
  /// written all the same). Throws aorl::Error if a loss becomes NaN or infinite (the last checkpoint is kept).
  bool train(const TrainOptions& options = {});

  /// One outer iteration: collect an episode, then train (after the warm-up). Returns its log row. `stop_requested`
  /// is polled during the actor pre-training and the DAgger rounds, where one step may take tens of ms and a run tens
  /// of thousands: true there abandons those steps (actor and sampler as before them) and sets
  /// counters.learning_pending; the next call (e.g. after a checkpoint round trip) then does this episode's learning
  /// instead of collecting a new one.
  EpisodeLog train_episode(const std::function<bool()>& stop_requested = {});

  /// The actor pre-training (pretrain_steps steps on the replay): true when done; false, with the actor and the
  /// replay's sampler as they were before, when `stop_requested` said so first.
  bool pretrain_actor(const std::function<bool()>& stop_requested = {});

  /// `steps` supervised steps (pretrain_step, a fresh Adam of `lr`) on the replay, then the target actor set to the
  /// actor; returns their mean MSE (rad^2), or nothing, with the actor and the replay's sampler as they were before,
  /// when `stop_requested` said so first. `what` names them in the progress lines.
  std::optional<double> supervised_steps(std::int64_t steps, double lr, const char* what,
                                         const std::function<bool()>& stop_requested = {});

  /// Runs one episode with the policy (or the teacher when `use_teacher`) plus noise of `sigma_rad`, on the
  /// environment reset with `seed`. `offset` [action size], if given, is added to the command of frame
  /// `offset_frame` only (the critic check's perturbed episodes, critic_check.hpp).
  Rollout collect(std::uint64_t seed, double sigma_rad, bool use_teacher, const Eigen::VectorXd* offset = nullptr,
                  std::int64_t offset_frame = 0);

  /// One training step on `batch`: targets, critic update, actor update (unless `update_actor` is false), target
  /// update. Throws aorl::Error on a non-finite loss before any parameter changes.
  TrainStepStats update(const SequenceBatch& batch, bool update_actor = true);

  /// Whether training step `train_step` (counted from 0) updates the actor: from config.critic_warmup_steps on.
  bool actor_learns_at(std::int64_t train_step) const;

  /// One supervised step fitting the actor to the teacher on `batch`: to the integrator a_t = g (pi/2) o_t, or, with a
  /// `teacher` set, to the batch's stored commands (those of the teacher's episodes); returns the MSE, rad^2.
  double pretrain_step(const SequenceBatch& batch, torch::optim::Optimizer& optimizer);

  /// What the supervised steps fit at `inputs` [l, N, input size] of `batch`: the integrator's command without a
  /// teacher, else the teacher's labels (dagger) or the stored commands, within the actor's reach; [l, N, action], rad.
  torch::Tensor supervised_target(const SequenceBatch& batch, const torch::Tensor& inputs) const;

  /// Columns first .. first + count - 1 of the observation o_t in `inputs` [l, N, input size]; [l, N, count].
  torch::Tensor observed(const torch::Tensor& inputs, std::int64_t first, std::int64_t count) const;

  /// The integrator's command a_t = g (pi/2) o_t (config.integrator_gain) for the observations of `inputs`
  /// [l, N, input size], clamped inside the reach of the actor's tanh; [l, N, action size], rad.
  torch::Tensor integrator_command(const torch::Tensor& inputs) const;
  /// A residual actor's base commands b_t in `inputs` [l, N, input size] (the end of its observation); [l, N, action
  /// size], rad.
  torch::Tensor base_command(const torch::Tensor& inputs) const;
  /// The target of the behaviour-cloning term at `inputs` [l, N, *] of `batch`: the integrator's command or, with
  /// bc_target = "initial_actor", reference_actor's (from the windows' initial states, without gradient).
  torch::Tensor behaviour_command(const torch::Tensor& inputs, const SequenceBatch& batch);
  /// Sets reference_actor to a frozen copy of the actor when bc_target = "initial_actor"; otherwise nothing.
  void set_reference_actor();

  /// Residual RMS (lambda/D) of noise-free episodes of the current policy on config.eval_episodes fixed seeds.
  double evaluate();

  /// The same, with the RMS after the first config.eval_settle_frames of each episode.
  EvaluationRms evaluation();

  /// The environment seeds of the evaluation episodes (to evaluate other controllers on the same realizations).
  std::vector<std::uint64_t> eval_seeds() const;

  /// The losses of one step, with their graphs (for update() and for tests).
  struct Losses {
    torch::Tensor critic_loss;  ///< Scalar, graph into the critic only.
    torch::Tensor actor_loss;   ///< Scalar, graph into the actor and the critic's head (features detached).
    torch::Tensor bc_distance;  ///< E[(pi - a_bc)^2] / E[a_bc^2], no graph; undefined unless bc_weight > 0.
    torch::Tensor q;            ///< Q(h_t, a_t), [l, N, 1].
    torch::Tensor y;            ///< Targets, [l, N, 1], no graph.
  };
  Losses losses(const SequenceBatch& batch);

  /// The LSTM states at the first frame of each window, for each network, by config.initial_state.
  struct WindowStates {
    LstmState actor, critic, target_actor, target_critic;
  };
  WindowStates window_states(const SequenceBatch& batch);

  /// Samples a training batch from the replay buffer (draws from replay_rng).
  SequenceBatch sample();

  /// Starts policy_best again at the current episode (TrainOptions::environment_changed), moving dir/policy_best to
  /// dir/policy_best_to_episode_K.
  void restart_best(const std::filesystem::path& dir);

  /// Checkpoint of everything (networks, targets, optimizers, replay, random states, counters, log) and its
  /// restoration; see checkpoint.hpp for the format.
  void save_checkpoint(const std::filesystem::path& file) const;
  void load_checkpoint(const std::filesystem::path& file);

  /// Whether the actor has learned anything yet (pre-training, init_policy, RL or DAgger steps): before, it is its
  /// random initialization, which is neither evaluated nor written as a policy.
  bool actor_learned() const;

  /// Writes the actor as a policy directory (policy.pt + rdpg.toml), loadable by RlPolicy.
  void save_policy(const std::filesystem::path& dir) const;
  /// Sets the actor and its target to the policy at `path` (RdpgConfig::init_policy) and marks the pre-training
  /// done; a missing file, another kind or format version or another architecture is an aorl::Error. The first
  /// train_episode() of a fresh learner calls it for config.init_policy unless it has run already (call it first
  /// to see a bad file before anything else runs); a resumed learner has the actor in its checkpoint and does not
  /// read the file again.
  void start_from_policy(const std::filesystem::path& path);

  RdpgConfig config;
  NetworkConfig network;
  loop::Environment& env;
  /// The teacher when it is not the integrator (config.teacher), set by the caller before training; null = the
  /// integrator a_t = g (pi/2) o_t. Not in checkpoints: a resumed run is handed it again.
  std::unique_ptr<control::Controller> teacher;
  /// With config.residual: the base controller whose commands the actor corrects (that of the ResidualEnvironment
  /// `env`), set by the caller and written with every policy. Not owned; not in checkpoints.
  const control::Controller* base = nullptr;
  torch::Device device;
  RandomStreams streams;

  Actor actor{nullptr};
  Critic critic{nullptr};
  Actor target_actor{nullptr};
  Critic target_critic{nullptr};
  /// With bc_target = "initial_actor": the actor as RL started, frozen (set by the pre-training's end and by
  /// start_from_policy(); in checkpoints); else null.
  Actor reference_actor{nullptr};
  std::unique_ptr<torch::optim::Adam> actor_optimizer;
  std::unique_ptr<torch::optim::Adam> critic_optimizer;

  ReplayBuffer replay;
  ExplorationSchedule exploration;
  GaussianNoise noise;  ///< Stream "exploration".
  Rng replay_rng;       ///< Stream "replay".
  RdpgCounters counters;
  std::vector<EpisodeLog> log;
};

}  // namespace aorl::rl
