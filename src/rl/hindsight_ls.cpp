#include "aorl/rl/hindsight_ls.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>
#include <toml++/toml.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <variant>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/delay.hpp"
#include "aorl/rt/controller.hpp"

namespace aorl::rl {

// ---------------------------------------------------------------------------------------------------------------
// The keys: one table from which --ls key=value, the [hindsight_ls] table, to_toml, the ranges and the docs come.

namespace {

using Member = std::variant<std::int64_t HindsightLsConfig::*, double HindsightLsConfig::*,
                            std::vector<std::int64_t> HindsightLsConfig::*>;

struct Field {
  HindsightLsKey key;
  Member member;
};

constexpr double kInf = std::numeric_limits<double>::infinity();

const std::vector<Field>& fields() {
  using C = HindsightLsConfig;
  static const std::vector<Field> table = {
      {{"episodes", "episodes", 1, 1e6, "Episodes to collect in total."}, &C::episodes},
      {{"episode_frames", "frames", 0, 1e8,
        "Frames per training and validation episode; 0 = the scenario's loop.episode_length."},
       &C::episode_frames},
      {{"warmup_episodes", "episodes", 1, 1e6, "Episodes flown by the integrator before the first fit."},
       &C::warmup_episodes},
      {{"exploration", "(pi/2) RMS_integrator", 0, 10,
        "Gaussian exploration noise per command component, in units of the integrator's residual as a command."},
       &C::exploration},
      {{"replay_episodes", "episodes", 1, 1e6, "The fit uses the last this many episodes."}, &C::replay_episodes},
      {{"observation_history", "frames", 1, 1e4, "Past pseudo-open-loop measurements in the inputs."},
       &C::observation_history},
      {{"input_memory", "frames", 1, 1e8,
        "Time constants of the long averages in the inputs; those above episode_frames / 5 are left out."},
       &C::input_memory},
      {{"input_segments", "frames", 1, 1e8,
        "Ascending episode frames where the policy switches to its next linear map; those at or past "
        "episode_frames are left out."},
       &C::input_segments},
      {{"ridge", "", 0, 1, "Ridge of the least-squares fit, relative to each input's energy."}, &C::ridge},
      {{"action_limit_rad", "rad RMS", 0, kInf,
        "L: the policy's commands are L tanh(S x); 0 = 4 x the loop's action limit (tanh nearly linear within it)."},
       &C::action_limit_rad},
      {{"lag_frames", "frames", 0, 1000,
        "Lag k of the hindsight target and of the pseudo-open-loop inputs; 0 = the scenario's loop.lag_frames (on a "
        "bench: bench.delay.min_frames)."},
       &C::lag_frames},
      {{"lag_jitter_frames", "frames", -1, 1000,
        "Extra lag J of a varying delay (k..k+J); -1 = the scenario's loop.lag_jitter_frames (on a bench: "
        "bench.delay.max_frames - min_frames)."},
       &C::lag_jitter_frames},
      {{"validate_every", "episodes", 0, 1e6,
        "Validation of the fitted policy every this many episodes after the warm-up (and after the last); 0 = "
        "never."},
       &C::validate_every},
      {{"validation_episodes", "episodes", 1, 1000, "Validation episodes, on seeds of their own."},
       &C::validation_episodes},
      {{"seed", "", 0, 9.007199254740992e15, "Seed of the episodes, the exploration and the validation."}, &C::seed},
  };
  return table;
}

const Field& field(const std::string& key) {
  for (const auto& f : fields()) {
    if (key == f.key.name) return f;
  }
  std::vector<std::string> names;
  for (const auto& f : fields()) names.emplace_back(f.key.name);
  fail("unknown hindsight_ls key '{}' (keys: {})", key, fmt::join(names, ", "));
}

void check_range(const Field& f, double value, const std::string& source) {
  if (!(value >= f.key.min && value <= f.key.max)) {
    fail("{}hindsight_ls.{} = {} is out of range [{}, {}]{}", source, f.key.name, value, f.key.min, f.key.max,
         *f.key.unit ? fmt::format(" ({})", f.key.unit) : std::string{});
  }
}

// Sets field f from a TOML node; `source` prefixes errors ("file: ").
void set_from_node(HindsightLsConfig& c, const Field& f, const toml::node& node, const std::string& source) {
  const auto bad = [&](const char* expected) {
    std::ostringstream text;
    node.visit([&text](const auto& n) { text << n; });
    fail("{}hindsight_ls.{} = {}: expected {}", source, f.key.name, text.str(), expected);
  };
  std::visit(
      [&](auto member) {
        using T = std::remove_cvref_t<decltype(c.*member)>;
        if constexpr (std::is_same_v<T, std::int64_t>) {
          const auto v = node.value<std::int64_t>();
          if (!node.is_integer() || !v) bad("an integer");
          check_range(f, static_cast<double>(*v), source);
          c.*member = *v;
        } else if constexpr (std::is_same_v<T, double>) {
          const auto v = node.value<double>();
          if (!(node.is_floating_point() || node.is_integer()) || !v) bad("a number");
          check_range(f, *v, source);
          c.*member = *v;
        } else {
          const toml::array* a = node.as_array();
          if (a == nullptr) bad("an array of integers");
          std::vector<std::int64_t> list;
          for (const auto& e : *a) {
            const auto v = e.value<std::int64_t>();
            if (!e.is_integer() || !v) bad("an array of integers");
            check_range(f, static_cast<double>(*v), source);
            list.push_back(*v);
          }
          c.*member = list;
        }
      },
      f.member);
}

std::string value_text(const HindsightLsConfig& c, const Field& f) {
  return std::visit(
      [&](auto member) -> std::string {
        using T = std::remove_cvref_t<decltype(c.*member)>;
        if constexpr (std::is_same_v<T, std::vector<std::int64_t>>) {
          return fmt::format("[{}]", fmt::join(c.*member, ", "));
        } else {
          return fmt::format("{}", c.*member);
        }
      },
      f.member);
}

}  // namespace

const std::vector<HindsightLsKey>& hindsight_ls_keys() {
  static const std::vector<HindsightLsKey> keys = [] {
    std::vector<HindsightLsKey> k;
    for (const auto& f : fields()) k.push_back(f.key);
    return k;
  }();
  return keys;
}

void set_hindsight_ls_key(HindsightLsConfig& config, const std::string& key, const std::string& value) {
  const Field& f = field(key);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    fail("hindsight_ls.{} = '{}': not a TOML value (e.g. 20, 1e-9, [2000, 6000])", key, value);
  }
  set_from_node(config, f, *parsed.get("v"), "");
  config.validate();
}

std::vector<std::string> apply_hindsight_ls_table(HindsightLsConfig& config, const std::string& toml_text,
                                                  const std::string& source,
                                                  const std::vector<std::string>& overrides) {
  std::vector<std::string> set;
  if (!toml_text.empty()) {
    toml::table root;
    try {
      root = toml::parse(toml_text);
    } catch (const toml::parse_error& e) {
      fail("{}: {}", source, e.description());
    }
    if (const toml::table* table = root["hindsight_ls"].as_table()) {
      for (const auto& [name, node] : *table) {
        const std::string key(name.str());
        set_from_node(config, field(key), node, source + ": ");
        set.push_back(key);
      }
    }
  }
  for (const auto& assignment : overrides) {
    const auto eq = assignment.find('=');
    if (eq == std::string::npos) fail("--ls {}: expected key=value", assignment);
    const std::string key = assignment.substr(0, eq);
    set_hindsight_ls_key(config, key, assignment.substr(eq + 1));
    set.push_back(key);
  }
  config.validate();
  return set;
}

std::string describe_hindsight_ls_keys() {
  const HindsightLsConfig defaults;
  std::string s;
  for (const auto& f : fields()) {
    s += fmt::format("hindsight_ls.{} = {}  # {} ({}{}[{}, {}])\n", f.key.name, value_text(defaults, f), f.key.doc,
                     f.key.unit, *f.key.unit ? ", " : "", f.key.min, f.key.max);
  }
  return s;
}

void HindsightLsConfig::validate() const {
  for (const auto& f : fields()) {
    std::visit(
        [&](auto member) {
          using T = std::remove_cvref_t<decltype(this->*member)>;
          if constexpr (std::is_same_v<T, std::vector<std::int64_t>>) {
            for (const auto v : this->*member) check_range(f, static_cast<double>(v), "");
          } else {
            check_range(f, static_cast<double>(this->*member), "");
          }
        },
        f.member);
  }
  for (std::size_t i = 1; i < input_segments.size(); ++i) {
    if (input_segments[i] <= input_segments[i - 1]) {
      fail("hindsight_ls.input_segments must be ascending, got [{}]", fmt::join(input_segments, ", "));
    }
  }
}

std::string HindsightLsConfig::to_toml() const {
  std::string s = "[hindsight_ls]\n";
  for (const auto& f : fields()) s += fmt::format("{} = {}\n", f.key.name, value_text(*this, f));
  return s;
}

// ---------------------------------------------------------------------------------------------------------------
// The learner

HindsightLs::HindsightLs(const HindsightLsConfig& config, loop::Environment& env, const LoopFacts& loop)
    : config_(config), env_(env), loop_(loop), streams_(static_cast<std::uint64_t>(config.seed)) {
  config_.validate();
  lag_ = config_.lag_frames > 0 ? static_cast<int>(config_.lag_frames) : loop.lag_frames;
  jitter_ = config_.lag_jitter_frames >= 0 ? static_cast<int>(config_.lag_jitter_frames) : loop.lag_jitter_frames;
  if (lag_ < 1) fail("hindsight_ls: the loop's lag must be >= 1 frame, got {}", lag_);
  q_ = loop::shown_lag_probabilities(lag_, jitter_);
  if (!(loop.integrator_rms > 0.0) || !std::isfinite(loop.integrator_rms)) {
    fail("hindsight_ls: the integrator's residual RMS must be finite and > 0 (it scales the exploration), got {}",
         loop.integrator_rms);
  }
  sigma_rad_ = config_.exploration * units::kRadPerLambdaD * loop.integrator_rms;
  // The tanh's scale: well past the commands the loop takes, so that the map is fitted where tanh is nearly linear
  // (the first fits, on the integrator's episodes, ask for increments near the loop's whole disturbance).
  if (config_.action_limit_rad == 0.0) config_.action_limit_rad = 4.0 * env.action_limit();
  if (!(config_.action_limit_rad > 0.0) || !std::isfinite(config_.action_limit_rad)) {
    fail("hindsight_ls.action_limit_rad = 0 takes 4 x the loop's action limit, which is {}: set it",
         env.action_limit());
  }

  // The rows: o_t, the commands still in flight and their sum, then (with as many observations as commands) the
  // pseudo-open-loop measurements of the last frames and their averages; one block per segment.
  const auto T = static_cast<std::int64_t>(env.episode_length());
  features_.observation_size = static_cast<std::int64_t>(env.observation_size());
  features_.action_size = static_cast<std::int64_t>(env.action_size());
  if (features_.observation_size < features_.action_size) {
    fail(
        "hindsight_ls: the target reads the first {} observation components as the residual, but the environment "
        "has {}",
        features_.action_size, features_.observation_size);
  }
  features_.command_integral = true;
  features_.command_history = std::max(1, lag_ + jitter_ - 1);
  features_.pseudo_open_loop = features_.observation_size == features_.action_size ? lag_ : 0;
  features_.observation_history = config_.observation_history;
  for (const auto tau : config_.input_memory) {
    if (5 * tau <= T) features_.input_memory.push_back(tau);
  }
  for (const auto b : config_.input_segments) {
    if (b < T) features_.input_segments.push_back(b);
  }
  features_.validate();
}

std::vector<std::uint64_t> HindsightLs::validation_seeds() const {
  std::vector<std::uint64_t> seeds;
  for (std::int64_t i = 0; i < config_.validation_episodes; ++i) {
    seeds.push_back(streams_.derive("validation", static_cast<std::uint64_t>(i)));
  }
  return seeds;
}

std::vector<std::uint64_t> HindsightLs::evaluation_seeds(std::int64_t count) const {
  std::vector<std::uint64_t> seeds;
  for (std::int64_t i = 0; i < count; ++i)
    seeds.push_back(streams_.derive("evaluation", static_cast<std::uint64_t>(i)));
  return seeds;
}

EvaluationRms HindsightLs::evaluate(const rt::Model& model, const std::vector<std::uint64_t>& seeds) {
  rt::PolicyController policy(model, {}, "hindsight-ls");
  return rl::evaluate(env_, policy, seeds, 0);
}

HindsightLsEpisode HindsightLs::collect(std::int64_t episode, bool by_integrator) {
  const auto O = features_.observation_size, A = features_.action_size, I = features_.input_size();
  const auto T = static_cast<std::int64_t>(env_.episode_length());
  const double limit = env_.action_limit();
  Rng noise = streams_.stream("exploration", static_cast<std::uint64_t>(episode));
  std::optional<rt::PolicyController> policy;
  if (!by_integrator) policy.emplace(policy_, rt::Options{}, "hindsight-ls");

  std::vector<float> rows(static_cast<std::size_t>(T * I)), observations, actions;
  observations.reserve(static_cast<std::size_t>((T + 1) * O));
  actions.reserve(static_cast<std::size_t>(T * A));
  rt::InputRows row(features_);
  Eigen::VectorXd observation = env_.reset(streams_.derive("episode", static_cast<std::uint64_t>(episode)));
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(A), action(A);
  for (std::int64_t i = 0; i < O; ++i) observations.push_back(static_cast<float>(observation[i]));

  HindsightLsEpisode log;
  log.episode = episode;
  log.collector = by_integrator ? "integrator" : "policy";
  double squared = 0.0;
  std::int64_t t = 0;
  while (t < T) {
    // x_t, then the command: the integrator a_t = g (pi/2) o_t or the policy, plus exploration noise.
    row.write(observation, rows.data() + t * I);
    if (policy) {
      policy->act(observation, previous, action);
    } else {
      action = loop_.integrator_gain * units::kRadPerLambdaD * observation.head(A);
    }
    for (std::int64_t i = 0; i < A; ++i) action[i] += sigma_rad_ * standard_normal(noise);

    const loop::Step& step = env_.step(action);
    for (std::int64_t i = 0; i < A; ++i) {
      previous[i] = step.applied.size() == A ? step.applied[i] : std::clamp(action[i], -limit, limit);
      actions.push_back(static_cast<float>(previous[i]));
    }
    row.push(previous);
    observation = step.observation;
    for (std::int64_t i = 0; i < O; ++i) observations.push_back(static_cast<float>(observation[i]));
    squared += step.residual.squaredNorm();
    ++t;
    if (step.runaway) {
      log.runaway = true;
      break;
    }
    if (step.done) break;
  }
  log.frames = t;
  log.rms_lambda_d = t > 0 ? std::sqrt(squared / static_cast<double>(t)) : 0.0;
  // A run-away episode's last frames saw a saturated sensor: they leave the fit.
  const std::int64_t kept = log.runaway ? std::max<std::int64_t>(0, t - 100) : t;
  replay_.push_back(normal_equations(rows, observations, actions, kept));
  while (static_cast<std::int64_t>(replay_.size()) > config_.replay_episodes) replay_.erase(replay_.begin());
  return log;
}

HindsightLs::Normal HindsightLs::normal_equations(const std::vector<float>& rows,
                                                  const std::vector<float>& observations,
                                                  const std::vector<float>& actions, std::int64_t frames) const {
  const auto O = features_.observation_size, A = features_.action_size, I = features_.input_size();
  const int J = jitter_;
  Normal n;
  n.gram = Eigen::MatrixXd::Zero(I, I);
  n.cross = Eigen::MatrixXd::Zero(I, A);
  // The target needs o_{t+k+J}: frames t <= frames - k - J (observations 0 .. frames).
  const std::int64_t known = std::clamp<std::int64_t>(frames + 1 - (lag_ + J), 0, frames);
  if (known == 0) return n;

  // P_n = a_0 + ... + a_n, n = -1 .. frames - 1 (P_{-1} = 0), per component, at P[(n + 1) A + i].
  std::vector<double> P(static_cast<std::size_t>((frames + 1) * A), 0.0);
  for (std::int64_t s = 0; s < frames; ++s) {
    for (std::int64_t i = 0; i < A; ++i) {
      P[static_cast<std::size_t>((s + 1) * A + i)] = P[static_cast<std::size_t>(s * A + i)] + actions[s * A + i];
    }
  }
  const auto integral = [&](std::int64_t s, std::int64_t i) {  // P_s, zero before the episode
    return s < 0 ? 0.0 : P[static_cast<std::size_t>((s + 1) * A + i)];
  };
  constexpr double kReach = 1.0 - 1e-6;  // atanh of a target at the reach is infinite: just inside it
  const double L = config_.action_limit_rad;
  Eigen::MatrixXd Y(known, A);
  for (std::int64_t t = 0; t < known; ++t) {
    for (std::int64_t i = 0; i < A; ++i) {
      double target = -integral(t - 1, i);
      for (int j = 0; j <= J; ++j) {
        const double qj = q_[static_cast<std::size_t>(j)];
        target += qj * units::kRadPerLambdaD * observations[(t + lag_ + j) * O + i];
        for (int m = 0; m <= J; ++m) target += qj * q_[static_cast<std::size_t>(m)] * integral(t + j - m, i);
      }
      Y(t, i) = std::atanh(std::clamp(target / L, -kReach, kReach));
    }
  }
  const Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> X(rows.data(), known,
                                                                                                  I);
  const Eigen::MatrixXd Xd = X.cast<double>();
  n.gram.selfadjointView<Eigen::Lower>().rankUpdate(Xd.transpose());
  n.gram = n.gram.selfadjointView<Eigen::Lower>();
  n.cross = Xd.transpose() * Y;
  n.energy = Y.squaredNorm();
  n.frames = static_cast<double>(known);
  return n;
}

double HindsightLs::fit() {
  const auto A = features_.action_size, I = features_.input_size();
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(I, I), C = Eigen::MatrixXd::Zero(I, A);
  double energy = 0.0, frames = 0.0;
  for (const Normal& n : replay_) {
    G += n.gram;
    C += n.cross;
    energy += n.energy;
    frames += n.frames;
  }
  if (frames < static_cast<double>(I)) {
    fail("hindsight_ls: {} frames in the replay for {} inputs (longer episodes or more replay_episodes)", frames, I);
  }
  // A ridge relative to each input's energy (the long averages are nearly collinear); an input that is zero on every
  // frame (a segment the episodes never reach) gets a unit one, so its weight stays zero.
  Eigen::MatrixXd R = G;
  for (std::int64_t k = 0; k < I; ++k) R(k, k) += config_.ridge * (G(k, k) > 0.0 ? G(k, k) : 1.0);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(R);
  const Eigen::MatrixXd S = ldlt.solve(C);  // [I, A]
  if (ldlt.info() != Eigen::Success || !S.allFinite()) {
    fail(
        "hindsight_ls: the inputs are linearly dependent over the replay's {} frames; raise hindsight_ls.ridge (it "
        "is {})",
        frames, config_.ridge);
  }
  const double residual = energy - 2.0 * (S.array() * C.array()).sum() + (S.array() * (G * S).array()).sum();

  const double L = config_.action_limit_rad;
  rt::Model m;
  m.architecture = rt::kArchitectureLinear;
  m.observation_size = static_cast<std::uint32_t>(features_.observation_size);
  m.action_size = static_cast<std::uint32_t>(A);
  m.lstm_size = m.hidden_size = 0;
  m.command_history = static_cast<std::uint32_t>(features_.command_history);
  m.command_integral = features_.command_integral;
  m.observation_history = static_cast<std::uint32_t>(features_.observation_history);
  m.input_memory.assign(features_.input_memory.begin(), features_.input_memory.end());
  m.pseudo_open_loop = static_cast<std::uint32_t>(features_.pseudo_open_loop);
  m.input_segments.assign(features_.input_segments.begin(), features_.input_segments.end());
  m.description =
      fmt::format("hindsight-ls lag={} jitter={} frames={:.0f} episodes={}", lag_, jitter_, frames, replay_.size());
  m.input_offset.assign(static_cast<std::size_t>(I), 0.0F);
  m.input_scale.assign(static_cast<std::size_t>(I), 1.0F);
  m.out_bias.assign(static_cast<std::size_t>(A), 0.0F);
  m.output_scale.assign(static_cast<std::size_t>(A), static_cast<float>(L));
  m.output_offset.assign(static_cast<std::size_t>(A), 0.0F);
  m.skip_weight.resize(static_cast<std::size_t>(A * I));
  for (std::int64_t j = 0; j < A; ++j) {
    for (std::int64_t k = 0; k < I; ++k)
      m.skip_weight[static_cast<std::size_t>(j * I + k)] = static_cast<float>(S(k, j));
  }
  m.validate();
  policy_ = std::move(m);
  ++fits_;
  return std::sqrt(std::max(0.0, residual) / (frames * static_cast<double>(A)));
}

bool HindsightLs::train(const std::function<bool()>& stop_requested,
                        const std::function<void(const HindsightLsEpisode&)>& on_episode) {
  const auto started = std::chrono::steady_clock::now();
  const double wall_before = log_.empty() ? 0.0 : log_.back().wall_s;
  for (auto e = static_cast<std::int64_t>(log_.size()); e < config_.episodes; ++e) {
    // collect (the integrator during the warm-up, then the latest fit), store the episode's normal equations
    HindsightLsEpisode row = collect(e, e < config_.warmup_episodes);
    // fit S on the replay
    const std::int64_t after_warmup = e + 1 - config_.warmup_episodes;
    if (after_warmup >= 0) row.fit_residual = fit();
    // validate: the kept policy is the lowest validation RMS
    const bool last = e + 1 == config_.episodes;
    if (after_warmup >= 0 && config_.validate_every > 0 && (after_warmup % config_.validate_every == 0 || last)) {
      row.validation_rms = evaluate(policy_, validation_seeds()).rms;
      if (kept_rms_ < 0.0 || row.validation_rms < kept_rms_) {
        kept_rms_ = row.validation_rms;
        kept_ = policy_;
      }
    }
    row.wall_s = wall_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    log_.push_back(row);
    if (on_episode) on_episode(row);
    if (stop_requested && stop_requested() && !last) return false;
  }
  return true;
}

}  // namespace aorl::rl
