// RDPG's configuration: the presets, and ONE table of keys (name, unit, range, doc line) from which `--rdpg
// key=value`, a scenario's [rdpg] table, DIR/rdpg.toml, the range checks and docs/rl.md's key list come. The rules that
// tie keys together stay in RdpgConfig::validate.

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <type_traits>
#include <variant>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include "aorl/config/toml_reader.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/names.hpp"
#include "aorl/rl/rdpg.hpp"
#include "aorl/rl/rdpg_keys.hpp"

namespace aorl::rl {

std::string to_string(InitialState mode) {
  switch (mode) {
    case InitialState::kZero: return "zero";
    case InitialState::kStored: return "stored";
    case InitialState::kBurnIn: return "burn_in";
  }
  return "unknown";
}

InitialState parse_initial_state(std::string_view name) {
  return parse_name("initial_state", name, {InitialState::kZero, InitialState::kStored, InitialState::kBurnIn});
}

std::string to_string(Teacher teacher) {
  switch (teacher) {
    case Teacher::kIntegrator: return "integrator";
    case Teacher::kPredictive: return "predictive";
  }
  return "unknown";
}

Teacher parse_teacher(std::string_view name) {
  return parse_name("teacher", name, {Teacher::kIntegrator, Teacher::kPredictive});
}

std::string to_string(BcTarget target) {
  switch (target) {
    case BcTarget::kIntegrator: return "integrator";
    case BcTarget::kInitialActor: return "initial_actor";
  }
  return "unknown";
}

BcTarget parse_bc_target(std::string_view name) {
  return parse_name("bc_target", name, {BcTarget::kIntegrator, BcTarget::kInitialActor});
}

RdpgConfig RdpgConfig::paper() { return RdpgConfig{}; }

RdpgConfig RdpgConfig::stabilised() {
  // What made learning reliable here (docs/rl.md has the measurements): an actor that starts as the integrator
  // (collected and pre-trained on the integrator's warm-up episodes), a critic trained alone until its targets have
  // propagated over the servo lag (about lag / tau steps), small output layers, runaway episodes ended as absorbing
  // states, gradient clipping, and a ten times larger actor learning rate than the paper's.
  RdpgConfig c;
  c.output_init = 3e-3;
  c.terminate_on_runaway = true;
  c.pretrain_steps = 500;
  c.integrator_gain = 0.3;
  c.integrator_episodes = 5;
  c.critic_warmup_steps = 3000;
  c.actor_lr = 1e-4;
  c.max_grad_norm = 1.0;
  c.eval_every = 5;
  c.eval_episodes = 4;
  return c;
}

RdpgConfig RdpgConfig::preset(std::string_view name) {
  if (name == "paper") return paper();
  if (name == "stabilised") return stabilised();
  fail("unknown rdpg preset '{}': expected paper or stabilised", name);
}

// ---------------------------------------------------------------------------------------------------------------
// The keys

namespace {

using C = RdpgConfig;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// The values a number (or each element of a list) may take. Unbounded both ways = any.
struct Range {
  double min = -kInf;
  double max = kInf;
  bool min_open = false;  ///< min itself is out of range
  bool max_open = false;  ///< max itself is out of range
  const char* zero = "";  ///< what 0 means, shown in the range ("" = nothing special)

  bool contains(double v) const {
    return (min_open ? v > min : v >= min) && (max_open ? v < max : v <= max);
  }
  bool bounded() const { return min > -kInf || max < kInf; }
  // ">= 1", "> 0", "in (0, 1]", each with " (0 = off)" where 0 means something
  std::string text() const {
    std::string s;
    if (max == kInf) {
      s = fmt::format("{} {}", min_open ? ">" : ">=", min);
    } else {
      s = fmt::format("in {}{}, {}{}", min_open ? "(" : "[", min, max, max_open ? ")" : "]");
    }
    if (*zero) s += fmt::format(" (0 = {})", zero);
    return s;
  }
};

Range at_least(double min, const char* zero = "") { return {min, kInf, false, false, zero}; }
Range positive() { return {0.0, kInf, true, false, ""}; }
// A time constant of an exponential average, frames.
const Range kTimeConstants{1.0, static_cast<double>(1 << 30), false, false, ""};

template <typename E>
struct Choice {
  E C::*member;
  E (*parse)(std::string_view);
  std::string (*name)(E);
};

using Member = std::variant<std::int64_t C::*, int C::*, std::uint64_t C::*, double C::*, bool C::*, std::string C::*,
                            std::vector<std::int64_t> C::*, Choice<GateActivation>, Choice<InitialState>,
                            Choice<Teacher>, Choice<BcTarget>>;

struct Field {
  const char* name;
  const char* unit;
  Range range;
  const char* doc;
  Member member;
};

template <typename E>
Member choice(E C::*member, E (*parse)(std::string_view)) {
  return Choice<E>{member, parse, [](E e) { return rl::to_string(e); }};
}

// The keys in the order of DIR/rdpg.toml. The doc lines are those of docs/rl.md (a test compares them).
const std::vector<Field>& fields() {
  static const std::vector<Field> table = {
      // Networks (the paper's section 3.1.1).
      {"lstm_size", "units", at_least(1), "LSTM units of the actor and the critic.", &C::lstm_size},
      {"hidden_size", "units", at_least(1), "Units of their fully connected layer.", &C::hidden_size},
      {"gate_activation", "", {},
       "LSTM recurrent gate activation: hard_sigmoid_keras (the paper's), hard_sigmoid_torch or sigmoid.",
       choice(&C::gate_activation, &parse_gate_activation)},
      {"output_init", "", at_least(0, "the Keras default, the paper's"), "U(+-this) init of the output layers.",
       &C::output_init},
      {"observation_scale", "lambda/D", positive(), "The networks read o_t / this.", &C::observation_scale},
      {"action_scale", "rad RMS", positive(), "The networks read actions / this.", &C::action_scale},
      {"command_history", "frames", at_least(1),
       "k past commands in the state, s_t = (o_t, a_{t-1}, ..., a_{t-k}); 1 = the paper's (o_t, a_{t-1}).",
       &C::command_history},
      {"command_integral", "", {},
       "The sum of the commands since the episode start, u_{t-1}, in the state too (the corrector's commanded "
       "position).",
       &C::command_integral},
      {"input_memory", "frames", kTimeConstants,
       "Time constants of bias-corrected exponential averages of o_t and u_{t-1} in the state, e.g. [10, 100, 1000]; "
       "needs command_integral. [] = the paper's state.",
       &C::input_memory},
      // Optimisation (Table 2).
      {"actor_lr", "", positive(), "Adam learning rate of the actor.", &C::actor_lr},
      {"critic_lr", "", positive(), "Adam learning rate of the critic.", &C::critic_lr},
      {"tau", "", {0.0, 1.0, true, false, ""}, "Soft target update rate, after every training step.", &C::tau},
      {"gamma", "", {0.0, 1.0, false, true, ""}, "Discount factor.", &C::gamma},
      {"batch_size", "windows", at_least(1), "N, windows per training step.", &C::batch_size},
      {"sequence_length", "frames", at_least(1), "l, frames per window (truncated BPTT length).",
       &C::sequence_length},
      {"max_grad_norm", "", at_least(0, "no clipping"), "Clip each network's gradient to this global norm.",
       &C::max_grad_norm},
      {"bc_weight", "", at_least(0, "off"),
       "Weight of the behaviour-cloning term (TD3+BC): the actor minimises -E[Q] / E|Q| + w E[(pi - a_bc)^2] / "
       "E[a_bc^2].",
       &C::bc_weight},
      {"bc_target", "", {},
       "What the cloning term pulls toward: integrator (g (pi/2) o_t) or initial_actor (a frozen copy of the actor "
       "as RL started).",
       choice(&C::bc_target, &parse_bc_target)},
      // Episodes.
      {"episodes", "episodes", at_least(0), "Episodes to collect in total.", &C::episodes},
      {"warmup_episodes", "episodes", at_least(1), "Episodes collected before the first training step.",
       &C::warmup_episodes},
      {"train_steps_per_episode", "steps", at_least(0), "Training steps after each episode.",
       &C::train_steps_per_episode},
      {"replay_capacity", "episodes", at_least(1), "Episodes kept in the replay buffer (the oldest dropped).",
       &C::replay_capacity},
      // Exploration (eq. 10).
      {"sigma0_rad", "rad RMS", at_least(0), "Initial exploration noise sigma_0.", &C::sigma0_rad},
      {"exploration_decay", "", at_least(0), "zeta: sigma_k = sigma_0 / (1 + zeta k).", &C::exploration_decay},
      // The LSTM state at the start of a sampled window.
      {"initial_state", "", {},
       "The LSTM state at a window's first frame: zero, stored (as collected) or burn_in (run over burn_in frames "
       "before it).",
       choice(&C::initial_state, &parse_initial_state)},
      {"burn_in", "frames", at_least(0), "Frames of burn-in before each window (initial_state = burn_in).",
       &C::burn_in},
      // Stabilisers and teachers.
      {"reward_scale", "", positive(), "Rewards are multiplied by this before they are stored.", &C::reward_scale},
      {"terminate_on_runaway", "", {},
       "End an episode when the environment reports runaway; its last state is then absorbing, y = r / (1 - gamma).",
       &C::terminate_on_runaway},
      {"pretrain_steps", "steps", at_least(0, "none, the paper's"),
       "Supervised steps after the warm-up that fit the actor to the teacher.", &C::pretrain_steps},
      {"pretrain_lr", "", positive(), "Adam learning rate of the actor pre-training.", &C::pretrain_lr},
      {"init_policy", "", {},
       "Start the actor and its target from this policy (a policy folder or its policy.pt, same architecture) "
       "instead of the pre-training; \"\" = off.",
       &C::init_policy},
      {"integrator_gain", "", {}, "Loop gain g of the integrator that collects, pre-trains and clones.",
       &C::integrator_gain},
      {"integrator_episodes", "episodes", at_least(0, "never, the paper's"),
       "The first this many episodes are collected by the teacher plus exploration noise.", &C::integrator_episodes},
      {"teacher", "", {},
       "Who collects integrator_episodes and whom the pre-training fits: integrator, or predictive (fitted by aorl "
       "train on the simulated scenario).",
       choice(&C::teacher, &parse_teacher)},
      {"teacher_history", "frames", at_least(1), "Past frames of the predictive teacher's predictor.",
       &C::teacher_history},
      {"teacher_startup", "", {},
       "The predictive teacher has startup predictors for the frames before teacher_history have been seen.",
       &C::teacher_startup},
      {"teacher_averages", "frames", kTimeConstants,
       "Time constants of exponential averages of the whole past the predictive teacher uses too; [] = none.",
       &C::teacher_averages},
      {"teacher_id_seconds", "s", at_least(0, "the longest of 20 s, 8192 frames and 60 frames per frame of memory"),
       "Seconds of the identification run the predictive teacher is fitted on.", &C::teacher_id_seconds},
      {"dagger", "", {},
       "DAgger in place of RL: the teacher labels every frame, also on the policy's trajectory, and each episode is "
       "followed by train_steps_per_episode supervised steps; needs teacher = predictive.",
       &C::dagger},
      {"dagger_lr", "", at_least(0, "pretrain_lr"), "Adam learning rate of the DAgger rounds.", &C::dagger_lr},
      {"residual", "", {},
       "The actor's action is a correction added to the teacher's command (control::ResidualEnvironment); it starts at "
       "zero.",
       &C::residual},
      {"critic_warmup_steps", "steps", at_least(0), "Training steps that update only the critic.",
       &C::critic_warmup_steps},
      {"supervise_lambda_d", "lambda/D", at_least(0, "off"),
       "Supervised collection: while some |o_j| exceeds this, the integrator drives until supervise_frames frames "
       "are back in range.",
       &C::supervise_lambda_d},
      {"supervise_frames", "frames", at_least(1), "In-range frames before the policy drives again.",
       &C::supervise_frames},
      // Evaluation and bookkeeping.
      {"eval_every", "episodes", at_least(0, "never"), "Noise-free evaluation episodes every this many episodes.",
       &C::eval_every},
      {"eval_episodes", "episodes", at_least(1), "Evaluation episodes each time (fixed seeds).", &C::eval_episodes},
      {"eval_settle_frames", "frames", at_least(0),
       "The settled evaluation RMS leaves out these first frames of each evaluation episode.",
       &C::eval_settle_frames},
      {"checkpoint_every", "episodes", at_least(0, "at the end only"),
       "Write a checkpoint every this many episodes (and at the end).", &C::checkpoint_every},
      {"seed", "", {}, "Seeds network initialisation, exploration, replay sampling and episodes.", &C::seed},
      {"threads", "", at_least(1), "torch's intra-op threads; 1 gives bit-identical reruns.", &C::threads},
      {"device", "", {}, "torch device of the networks: cpu, cuda, cuda:1.", &C::device},
  };
  return table;
}

template <typename T>
T node_value(const toml::node& node, const char* type) {
  if (auto v = node.value<T>()) return *v;
  fail("expected {}", type);
}

// Sets field f from a TOML node (no range check: validate() checks every key once all are set).
void set_field(RdpgConfig& c, const Field& f, const toml::node& node) {
  std::visit(
      [&](auto member) {
        using M = decltype(member);
        if constexpr (std::is_same_v<M, double C::*>) {
          c.*member = node_value<double>(node, "a number");
        } else if constexpr (std::is_same_v<M, bool C::*>) {
          c.*member = node_value<bool>(node, "true or false");
        } else if constexpr (std::is_same_v<M, std::string C::*>) {
          c.*member = node_value<std::string>(node, "a string");
        } else if constexpr (std::is_same_v<M, std::vector<std::int64_t> C::*>) {
          const auto* array = node.as_array();
          if (!array) fail("expected an array of integers, e.g. [10, 100]");
          std::vector<std::int64_t> values;
          for (const auto& item : *array) values.push_back(node_value<std::int64_t>(item, "an array of integers"));
          c.*member = values;
        } else if constexpr (std::is_member_object_pointer_v<M>) {  // the integers
          using T = std::remove_cvref_t<decltype(c.*member)>;
          c.*member = static_cast<T>(node_value<std::int64_t>(node, "an integer"));
        } else {  // a named choice: parse() names the accepted values when it fails
          c.*(member.member) = member.parse(node_value<std::string>(node, "a string"));
        }
      },
      f.member);
}

// A TOML float: shortest round-trip form, always with a decimal point or exponent.
std::string toml_float(double v) {
  auto s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

// A TOML basic string: quoted, with backslashes, quotes and control characters escaped (e.g. in a path).
std::string toml_string(const std::string& v) {
  std::string s = "\"";
  for (const char ch : v) {
    if (ch == '"' || ch == '\\') {
      s += '\\';
      s += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) {
      s += fmt::format("\\u{:04X}", static_cast<unsigned char>(ch));
    } else {
      s += ch;
    }
  }
  return s + '"';
}

// Field f's value in `c` as a TOML value.
std::string value_text(const RdpgConfig& c, const Field& f) {
  return std::visit(
      [&](auto member) -> std::string {
        using M = decltype(member);
        if constexpr (std::is_same_v<M, double C::*>) {
          return toml_float(c.*member);
        } else if constexpr (std::is_same_v<M, bool C::*>) {
          return c.*member ? "true" : "false";
        } else if constexpr (std::is_same_v<M, std::string C::*>) {
          return toml_string(c.*member);
        } else if constexpr (std::is_same_v<M, std::vector<std::int64_t> C::*>) {
          return fmt::format("[{}]", fmt::join(c.*member, ", "));
        } else if constexpr (std::is_member_object_pointer_v<M>) {
          return fmt::format("{}", c.*member);
        } else {
          return toml_string(member.name(c.*(member.member)));
        }
      },
      f.member);
}

// Checks field f's value (each element of a list) against its range; a real must be finite.
void check_range(const RdpgConfig& c, const Field& f) {
  if (const auto* real = std::get_if<double C::*>(&f.member)) {
    const double v = c.**real;
    if (!std::isfinite(v) || !f.range.contains(v)) {
      fail("rdpg.{} must be {}, got {}", f.name, f.range.bounded() ? f.range.text() : std::string("finite"), v);
    }
    return;
  }
  if (!f.range.bounded()) return;
  std::visit(
      [&](auto member) {
        using M = decltype(member);
        if constexpr (std::is_same_v<M, std::vector<std::int64_t> C::*>) {
          for (const auto v : c.*member) {
            if (!f.range.contains(static_cast<double>(v))) {
              fail("rdpg.{}: time constants must be >= {} frame and <= 2^30, got {}", f.name, f.range.min, v);
            }
          }
        } else if constexpr (std::is_member_object_pointer_v<M> && !std::is_same_v<M, bool C::*> &&
                             !std::is_same_v<M, std::string C::*>) {
          const double v = static_cast<double>(c.*member);
          if (!f.range.contains(v)) fail("rdpg.{} must be {}, got {}", f.name, f.range.text(), c.*member);
        }
      },
      f.member);
}

const Field* find_field(const std::string& key) {
  for (const auto& f : fields()) {
    if (key == f.name) return &f;
  }
  return nullptr;
}

// Keys removed from RdpgConfig, with the value at which the learner did what it does now. Every rdpg.toml, checkpoint
// and policy written before lists them: such a key is accepted at that value (and ignored), any other is an error.
// (An array's old default is the empty array.)
struct RetiredKey {
  const char* key;
  std::variant<std::int64_t, double, bool, std::string, std::vector<std::int64_t>> old_default;
};
const std::vector<RetiredKey>& retired_keys() {
  static const std::vector<RetiredKey> keys{
      {"critic_head", std::string("mlp")},  {"actor_optimizer", std::string("adam")},
      {"n_step", std::int64_t{1}},          {"twin_critics", false},
      {"target_noise_rad", 0.0},            {"target_noise_clip_rad", 0.0},
      {"actor_delay", std::int64_t{1}},     {"reward_shift", std::int64_t{0}},
      // superseded by the hindsight least-squares learner (rl/hindsight_ls.hpp)
      {"observation_history", std::int64_t{1}}, {"pseudo_open_loop", std::int64_t{0}},
      {"input_segments", std::vector<std::int64_t>{}}, {"actor_skip", false},
      {"skip_fit", false},                  {"skip_fit_target", std::string("teacher")},
      {"skip_fit_ridge", 1e-9},             {"hindsight_frames", std::int64_t{3}},
      {"hindsight_next_weight", 0.0},       {"hindsight_jitter_frames", std::int64_t{0}},
      {"skip_only", false},
  };
  return keys;
}

// If `key` is a retired key: checks that `node` holds its old default (else throws) and returns true.
bool accept_retired(const std::string& key, const toml::node& node) {
  const auto it = std::find_if(retired_keys().begin(), retired_keys().end(),
                               [&key](const RetiredKey& r) { return key == r.key; });
  if (it == retired_keys().end()) return false;
  const bool is_default = std::visit(
      [&node](const auto& value) {
        using T = std::decay_t<decltype(value)>;
        if constexpr (std::is_same_v<T, std::vector<std::int64_t>>) {
          const auto* array = node.as_array();
          return array != nullptr && array->empty();
        } else {
          const auto v = node.value<T>();
          return v.has_value() && *v == value;
        }
      },
      it->old_default);
  if (!is_default) {
    std::ostringstream shown;  // as to_toml writes values (strings in double quotes, reals in shortest form)
    if (const auto text = node.value_exact<std::string>()) {
      shown << toml_string(*text);
    } else if (const auto real = node.value_exact<double>()) {
      shown << toml_float(*real);
    } else if (const auto* array = node.as_array()) {
      shown << '[';
      for (std::size_t i = 0; i < array->size(); ++i) {
        if (i > 0) shown << ", ";
        array->get(i)->visit([&shown](const auto& value) { shown << value; });
      }
      shown << ']';
    } else {
      node.visit([&shown](const auto& value) { shown << value; });
    }
    const std::string old_text = std::visit(
        [](const auto& value) {
          using T = std::decay_t<decltype(value)>;
          if constexpr (std::is_same_v<T, std::string>) return toml_string(value);
          else if constexpr (std::is_same_v<T, double>) return toml_float(value);
          else if constexpr (std::is_same_v<T, bool>) return std::string(value ? "true" : "false");
          else if constexpr (std::is_same_v<T, std::int64_t>) return fmt::format("{}", value);
          else return fmt::format("[{}]", fmt::join(value, ", "));
        },
        it->old_default);
    fail("rdpg.{} = {}: this option was removed (only its old default {} is accepted, and ignored); its runs are "
         "recorded in benchmarks/RESULTS.md, section \"Removed RDPG options\"",
         key, shown.str(), old_text);
  }
  return true;
}


// Sets one key of `config` (not validated: keys that depend on each other may come in any order).
void set_node(RdpgConfig& config, const std::string& key, const toml::node& node) {
  if (accept_retired(key, node)) return;
  const Field* f = find_field(key);
  if (f == nullptr) {
    std::vector<std::string> keys;
    for (const auto& field : fields()) keys.emplace_back(field.name);
    fail("unknown key rdpg.{} (keys: {})", key, fmt::join(keys, ", "));
  }
  try {
    set_field(config, *f, node);
  } catch (const Error& e) {
    fail("rdpg.{}: {}", key, e.what());  // the parsers do not know their key
  }
}

// Sets the "key=value" overrides of `config` in order (not validated); returns the keys.
std::vector<std::string> set_overrides(RdpgConfig& config, const std::vector<std::string>& overrides) {
  std::vector<std::string> keys;
  for (const auto& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos) fail("rdpg override '{}' is not key=value", o);
    auto key = o.substr(0, eq);
    if (key.rfind("rdpg.", 0) == 0) key = key.substr(5);
    const auto parsed = config::parse_override_value(o.substr(eq + 1));
    set_node(config, key, *parsed.get("v"));
    keys.push_back(key);
  }
  return keys;
}

}  // namespace

const std::vector<RdpgKey>& rdpg_keys() {
  static const std::vector<RdpgKey> keys = [] {
    std::vector<RdpgKey> k;
    for (const auto& f : fields()) k.push_back({f.name, f.unit, f.range.bounded() ? f.range.text() : "", f.doc});
    return k;
  }();
  return keys;
}

std::string describe_rdpg_keys() {
  const RdpgConfig paper = RdpgConfig::paper(), stabilised = RdpgConfig::stabilised();
  std::string s;
  for (const auto& f : fields()) {
    std::vector<std::string> notes;
    if (*f.unit) notes.emplace_back(f.unit);
    if (f.range.bounded()) notes.push_back(f.range.text());
    const std::string value = value_text(paper, f), stabilised_value = value_text(stabilised, f);
    if (stabilised_value != value) notes.push_back("stabilised: " + stabilised_value);
    s += fmt::format("rdpg.{} = {}  # {}{}\n", f.name, value, f.doc,
                     notes.empty() ? std::string{} : fmt::format(" [{}]", fmt::join(notes, "; ")));
  }
  return s;
}

void RdpgConfig::validate() const {
  // The range of every key, from the table.
  for (const auto& f : fields()) check_range(*this, f);
  // The rules that tie keys together.
  if (!input_memory.empty() && !command_integral) {
    fail("rdpg.input_memory needs rdpg.command_integral = true (the averages are of o_t and of the command integral)");
  }
  if (teacher != Teacher::kIntegrator) {
    if (pretrain_steps > 0 && integrator_episodes < warmup_episodes) {
      fail("rdpg.teacher = \"{}\" pre-trains on the episodes it collected: rdpg.integrator_episodes ({}) must be >= "
           "rdpg.warmup_episodes ({})",
           rl::to_string(teacher), integrator_episodes, warmup_episodes);
    }
    if (bc_weight > 0.0 && bc_target == BcTarget::kIntegrator) {
      fail("rdpg.bc_weight clones the integrator (rdpg.bc_target), not rdpg.teacher = \"{}\": set one of them, or "
           "bc_target = \"initial_actor\"",
           rl::to_string(teacher));
    }
  }
  if (dagger) {
    if (teacher == Teacher::kIntegrator) {
      fail("rdpg.dagger needs a teacher to label the episodes: rdpg.teacher = \"predictive\"");
    }
    if (bc_weight > 0.0) fail("rdpg.dagger replaces RL by supervised steps: rdpg.bc_weight must be 0");
  }
  if (residual) {
    // The base controller (the teacher) is in the loop from the first frame: nothing to collect or fit it on. Every
    // key in the way is named at once (the stabilised preset's integrator pre-training sets two of them).
    std::vector<std::string> keys;
    if (integrator_episodes > 0) keys.push_back("rdpg.integrator_episodes = 0");
    if (pretrain_steps > 0) keys.push_back("rdpg.pretrain_steps = 0");
    if (dagger) keys.push_back("rdpg.dagger = false");
    if (bc_weight > 0.0 && bc_target == BcTarget::kIntegrator) {
      keys.push_back("rdpg.bc_target = \"initial_actor\" (the zero correction) or rdpg.bc_weight = 0");
    }
    if (supervise_lambda_d > 0.0) keys.push_back("rdpg.supervise_lambda_d = 0");
    if (!keys.empty()) {
      fail("rdpg.residual = true starts the actor as the base controller (the teacher) and corrects it: set {}",
           fmt::format("{}", fmt::join(keys, ", ")));
    }
  }
  if (bc_weight > 0.0 && bc_target == BcTarget::kInitialActor && pretrain_steps == 0 && init_policy.empty() &&
      !residual) {
    fail("rdpg.bc_target = \"initial_actor\" needs an actor to start from: pretrain_steps > 0, init_policy or "
         "residual");
  }
}

NetworkConfig RdpgConfig::network(const loop::Environment& env) const {
  validate();
  NetworkConfig n;
  n.observation_size = static_cast<std::int64_t>(env.observation_size());
  n.action_size = static_cast<std::int64_t>(env.action_size());
  n.lstm_size = lstm_size;
  n.hidden_size = hidden_size;
  n.gate_activation = gate_activation;
  n.action_limit = env.action_limit();
  n.output_init = output_init;
  n.observation_scale = observation_scale;
  n.action_scale = action_scale;
  n.command_history = command_history;
  n.command_integral = command_integral;
  n.input_memory = input_memory;
  return n;
}

std::string RdpgConfig::to_toml() const {
  std::string s;
  for (const auto& f : fields()) s += fmt::format("{} = {}\n", f.name, value_text(*this, f));
  return s;
}

void set_rdpg_key(RdpgConfig& config, const std::string& key, const std::string& value) {
  apply_rdpg_overrides(config, {key + "=" + value});
}

std::vector<std::string> apply_rdpg_overrides(RdpgConfig& config, const std::vector<std::string>& overrides) {
  RdpgConfig updated = config;
  auto keys = set_overrides(updated, overrides);
  updated.validate();  // once all are set
  config = updated;
  return keys;
}

std::vector<std::string> apply_rdpg_table(RdpgConfig& config, const std::string& toml_text, const std::string& source,
                                          const std::vector<std::string>& overrides) {
  std::vector<std::string> keys;
  toml::table doc;
  try {
    doc = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    fail("{}: {}", source, e.description());
  }
  const auto* table = doc.get_as<toml::table>("rdpg");
  if (table == nullptr && doc.contains("rdpg")) fail("{}: rdpg must be a table", source);
  RdpgConfig updated = config;
  try {
    if (table != nullptr) {
      for (const auto& [k, node] : *table) {
        const std::string key(k.str());
        set_node(updated, key, node);
        keys.push_back(key);
      }
    }
  } catch (const Error& e) {
    fail("{}: {}", source, e.what());
  }
  for (auto& k : set_overrides(updated, overrides)) keys.push_back(std::move(k));
  try {
    updated.validate();  // once all are set
  } catch (const Error& e) {
    if (overrides.empty()) fail("{}: {}", source, e.what());
    fail("{} with the overrides: {}", source, e.what());
  }
  config = updated;
  return keys;
}

void check_retired_rdpg_keys(const std::string& config_toml, const std::string& source) {
  toml::table table;
  try {
    table = toml::parse(config_toml, source);
  } catch (const toml::parse_error& e) {
    fail("{}: corrupt configuration: {}", source, e.description());
  }
  try {
    for (const auto& [k, node] : table) accept_retired(std::string(k.str()), node);
  } catch (const Error& e) {
    fail("{}: {}", source, e.what());
  }
}

}  // namespace aorl::rl
