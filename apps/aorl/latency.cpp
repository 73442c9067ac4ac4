// aorl latency: the per-step latency of the real-time runtime beside the LibTorch actor, on a closed-loop input
// sequence, and how far their commands differ. Meant to be run on the real-time machine itself.

#ifdef AORL_HAVE_TORCH

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "aorl/rl/policy.hpp"
#include "aorl/rl/rdpg.hpp"
#include "aorl/rt/kernel.hpp"
#include "aorl/rt/policy.hpp"
#include "commands.hpp"
#include "seed_check.hpp"
#include "common.hpp"
#include "rl_controller.hpp"

namespace aorl::cli {

namespace {

using Clock = std::chrono::steady_clock;

/// Percentiles and extremes of per-step durations, microseconds.
struct LatencyStats {
  double median_us = 0.0, p90_us = 0.0, p99_us = 0.0, p999_us = 0.0, max_us = 0.0, mean_us = 0.0, min_us = 0.0;
};

// Nearest-rank percentile of sorted samples.
double percentile(const std::vector<double>& sorted, double q) {
  const auto n = sorted.size();
  const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(n)));
  return sorted[std::min(n - 1, rank > 0 ? rank - 1 : 0)];
}

LatencyStats stats_of(std::vector<double> samples_us) {
  std::sort(samples_us.begin(), samples_us.end());
  LatencyStats s;
  s.median_us = percentile(samples_us, 0.5);
  s.p90_us = percentile(samples_us, 0.9);
  s.p99_us = percentile(samples_us, 0.99);
  s.p999_us = percentile(samples_us, 0.999);
  s.max_us = samples_us.back();
  s.min_us = samples_us.front();
  double sum = 0.0;
  for (const double v : samples_us) sum += v;
  s.mean_us = sum / static_cast<double>(samples_us.size());
  return s;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? line : line.substr(colon + 2);
    }
  }
  return "unknown";
}

double us(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

}  // namespace

void add_latency(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    std::string policy;
    std::size_t steps = 100000;
    std::size_t warmup = 2000;
    std::uint64_t seed = 1;
    int cpu = -1;
    int torch_threads = 1;
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "latency", "Per-step latency of the real-time runtime beside LibTorch on a closed loop; writes latency.json");
  options->scenario.add_to(*cmd);
  cmd->add_option("--policy", options->policy, "Policy folder written by `aorl train` (DIR/policy)")->required();
  cmd->add_option("--steps", options->steps, "Timed closed-loop steps")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--warmup", options->warmup, "Untimed steps first")->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the disturbance realization")
      ->check(kSeedCheck)->capture_default_str();
  cmd->add_option("--cpu", options->cpu, "Pin the timing thread to this CPU (-1: no pinning)")->capture_default_str();
  cmd->add_option("--torch-threads", options->torch_threads, "LibTorch intra-op threads")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--out", options->out, "Output folder for latency.json; default: print only");
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario scenario = options->scenario.load();
    if (options->cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(options->cpu, &set);
      if (pthread_setaffinity_np(pthread_self(), sizeof(set), &set) != 0) fail("--cpu {}: cannot pin", options->cpu);
    }

    // Both implementations of the same policy (a linear hindsight-ls policy has the runtime's only).
    rl::configure_runtime(options->torch_threads);
    const std::string policy = resolve_policy(options->policy);
    std::optional<rl::RlPolicy> torch_policy;
    if (!runtime_only(policy)) torch_policy.emplace(rl::RlPolicy::load(policy));
    const RuntimeModel runtime_model = load_runtime_model(policy);
    rt::Policy runtime(runtime_model.model);
    loop::TipTiltEnvironment env(scenario);
    if (runtime.observation_size() != env.observation_size() || runtime.action_size() != env.action_size()) {
      fail("{}: the policy's sizes do not match the scenario's", runtime_model.source);
    }
    const auto O = static_cast<Eigen::Index>(env.observation_size());
    const auto A = static_cast<Eigen::Index>(env.action_size());

    // The closed loop is driven by the runtime's commands; both get the same (o_t, a_{t-1}) every frame.
    const std::size_t total = options->warmup + options->steps;
    std::vector<double> rt_us, torch_us;
    rt_us.reserve(options->steps);
    torch_us.reserve(options->steps);
    Eigen::VectorXd observation = env.reset(options->seed), previous = Eigen::VectorXd::Zero(A), torch_action(A),
                    command_d(A);
    Eigen::VectorXf obs_f(O), prev_f = Eigen::VectorXf::Zero(A), cmd_f(A);
    double max_abs_diff = 0.0;
    std::uint64_t episode = 0;
    progress_line("latency: warming up...");
    for (std::size_t k = 0; k < total; ++k) {
      obs_f = observation.cast<float>();
      prev_f = previous.cast<float>();
      const auto t0 = Clock::now();
      runtime.step(obs_f.data(), prev_f.data(), cmd_f.data());
      const auto t1 = Clock::now();
      if (torch_policy) torch_policy->act(observation, previous, torch_action);
      const auto t2 = Clock::now();
      command_d = cmd_f.cast<double>();
      if (k >= options->warmup) {
        rt_us.push_back(us(t1 - t0));
        if (torch_policy) {
          torch_us.push_back(us(t2 - t1));
          max_abs_diff = std::max(max_abs_diff, (torch_action - command_d).cwiseAbs().maxCoeff());
        }
      }
      const loop::Step& s = env.step(command_d);
      previous = s.applied;
      observation = s.observation;
      if (s.done) {
        observation = env.reset(options->seed + ++episode);
        previous.setZero();
        runtime.reset();
        if (torch_policy) torch_policy->reset();
      }
      if ((k + 1) % 10000 == 0) progress_line(fmt::format("latency: {}/{} steps", k + 1, total));
    }
    progress_done();

    const LatencyStats r = stats_of(rt_us);
    const LatencyStats t = torch_policy ? stats_of(torch_us) : LatencyStats{};

    // Control: a busy wait as long as the runtime's median step, timed the same way. It touches no memory, so its
    // tail is what the operating system, interrupts or a hypervisor take from this thread: a runtime p99.9 close to
    // the control's is the machine's, not the policy's.
    std::vector<double> spin_us;
    spin_us.reserve(options->steps);
    const auto window =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::micro>(r.median_us));
    for (std::size_t k = 0; k < options->steps; ++k) {
      const auto t0 = Clock::now();
      auto t1 = t0;
      while (t1 - t0 < window) t1 = Clock::now();
      spin_us.push_back(us(t1 - t0));
    }
    const LatencyStats spin = stats_of(spin_us);
    const rt::Counters& c = runtime.counters();
    const nlohmann::json result{
        {"median_us", r.median_us},
        {"p90_us", r.p90_us},
        {"p99_us", r.p99_us},
        {"p999_us", r.p999_us},
        {"max_us", r.max_us},
        {"mean_us", r.mean_us},
        {"min_us", r.min_us},
        {"torch_median_us", t.median_us},
        {"torch_p99_us", t.p99_us},
        {"torch_p999_us", t.p999_us},
        {"torch_max_us", t.max_us},
        {"torch_mean_us", t.mean_us},
        {"speedup_median", t.median_us / r.median_us},
        {"spin_control_p99_us", spin.p99_us},
        {"spin_control_p999_us", spin.p999_us},
        {"spin_control_max_us", spin.max_us},
        {"max_abs_diff", max_abs_diff},
        {"steps", options->steps},
        {"warmup_steps", options->warmup},
        {"episodes", episode + 1},
        {"rt_nonfinite_inputs", c.nonfinite_inputs},
        {"rt_nonfinite_outputs", c.nonfinite_outputs},
        {"rt_clamped_steps", c.clamped},
        {"architecture",
         {{"observation_size", runtime.observation_size()},
          {"action_size", runtime.action_size()},
          {"lstm_size", runtime.lstm_size()},
          {"hidden_size", runtime.hidden_size()},
          {"gate", rt::to_string(runtime.gate())}}},
        {"policy", std::filesystem::absolute(options->policy).string()},
        {"runtime_source", runtime_model.source},
        {"scenario", scenario.name},
        {"seed", options->seed},
        {"cpu_model", cpu_model()},
        {"pinned_cpu", options->cpu},
        {"torch_threads", options->torch_threads},
        {"instruction_set", rt::detail::instruction_set()},
        {"timer", "std::chrono::steady_clock around each call; includes about 20-40 ns of timer overhead"},
        {"spin_control", "a busy wait of median_us timed like a step: the tail this machine adds to any computation"},
        {"units",
         {{"*_us", "microseconds per step"}, {"max_abs_diff", "action units (rad RMS), max over steps and axes"}}}};
    if (!options->out.empty()) {
      const std::filesystem::path dir = prepare_output(options->out, scenario, "latency", options->overwrite);
      io::write_json(dir / "latency.json", result);
    }
    std::printf("%zu closed-loop steps on %s (%s; runtime: %s)\n", options->steps, scenario.name.c_str(),
                cpu_model().c_str(), rt::detail::instruction_set());
    std::printf("             median     p99   p99.9     max   (us per step)\n");
    std::printf("  runtime  %7.3f %7.3f %7.3f %7.1f\n", r.median_us, r.p99_us, r.p999_us, r.max_us);
    if (torch_policy) {
      std::printf("  libtorch %7.3f %7.3f %7.3f %7.1f   (%.1fx the runtime's median)\n", t.median_us, t.p99_us,
                  t.p999_us, t.max_us, t.median_us / r.median_us);
    } else {
      std::printf("  libtorch    (none: %s is a linear runtime policy)\n", runtime_model.source.c_str());
    }
    std::printf("  control  %7.3f %7.3f %7.3f %7.1f   (busy wait of the runtime's median: the machine's own tail)\n",
                spin.median_us, spin.p99_us, spin.p999_us, spin.max_us);
    std::printf("  max |torch - runtime| = %.3g rad; runtime faults: %llu input, %llu output\n", max_abs_diff,
                static_cast<unsigned long long>(c.nonfinite_inputs),
                static_cast<unsigned long long>(c.nonfinite_outputs));
    if (!options->out.empty()) std::printf("-> %s\n", (std::filesystem::path(options->out) / "latency.json").c_str());
  });
}

}  // namespace aorl::cli

#endif  // AORL_HAVE_TORCH
