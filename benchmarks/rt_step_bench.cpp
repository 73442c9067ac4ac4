// One step of the real-time runtime (aorl::rt::Policy, float32 Eigen, no LibTorch) on closed-loop inputs: the
// paper's network (LSTM 64, FC 64, 2 observations + 2 previous commands in, 2 commands out) for each gate
// activation, the LSTM width sweep 32..256 (FC 64), and the C API.
//
// BM_RtStepLatency times every step on its own (steady_clock around the call) and reports the median, 99th and
// 99.9th percentiles and the maximum as counters (microseconds); its "Time" column includes the two clock reads.
// BM_RtStep is the same step without per-step timers (mean cost only); BM_RtStepLatencyColdCache evicts the caches
// between steps; BM_SpinControl is a busy wait timed the same way, the machine's own tail for comparison.
//
//   ./build-rt/rt_step_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <vector>

#include "aorl/config/scenario.hpp"
#include "aorl/control/integrator.hpp"
#include "aorl/loop/tiptilt_env.hpp"
#include "aorl/rt/aorl_rt.h"
#include "aorl/rt/kernel.hpp"
#include "aorl/rt/model.hpp"
#include "aorl/rt/policy.hpp"

namespace {

using aorl::rt::Gate;

// Closed-loop inputs (o_t, a_{t-1}) from the vibrations preset with the optics sensor, driven by an integrator at
// gain 0.35 so that they have the magnitudes of a working loop: 10,000 frames, 4 floats each.
const std::vector<float>& closed_loop_inputs() {
  static const std::vector<float> inputs = [] {
    aorl::loop::TipTiltEnvironment env(aorl::config::load_scenario("vibrations"));
    aorl::control::Integrator integrator(0.35);
    std::vector<float> out;
    Eigen::VectorXd observation = env.reset(1), previous = Eigen::VectorXd::Zero(2), action(2);
    integrator.reset();
    for (int t = 0; t < 10000; ++t) {
      for (int k = 0; k < 2; ++k) out.push_back(static_cast<float>(observation[k]));
      for (int k = 0; k < 2; ++k) out.push_back(static_cast<float>(previous[k]));
      integrator.act(observation, previous, action);
      const auto& s = env.step(action);
      previous = s.applied;
      observation = s.observation;
      if (s.done) {
        observation = env.reset(static_cast<std::uint64_t>(t) + 2);
        previous.setZero();
        integrator.reset();
      }
    }
    return out;
  }();
  return inputs;
}

constexpr std::size_t kFrames = 10000;

double percentile(const std::vector<double>& sorted, double q) {
  const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size() - 1, rank > 0 ? rank - 1 : 0)];
}

void report(benchmark::State& state, std::vector<double>& samples_us) {
  std::sort(samples_us.begin(), samples_us.end());
  state.counters["median_us"] = percentile(samples_us, 0.5);
  state.counters["p99_us"] = percentile(samples_us, 0.99);
  state.counters["p999_us"] = percentile(samples_us, 0.999);
  state.counters["max_us"] = samples_us.back();
}

aorl::rt::Model model_for(const benchmark::State& state) {
  return aorl::rt::random_model(2, 2, static_cast<std::uint32_t>(state.range(0)),
                                static_cast<std::uint32_t>(state.range(1)), static_cast<Gate>(state.range(2)), 1.0f,
                                42);
}

void label(benchmark::State& state) {
  state.SetLabel("lstm=" + std::to_string(state.range(0)) + " fc=" + std::to_string(state.range(1)) + " " +
                 aorl::rt::to_string(static_cast<Gate>(state.range(2))) + " isa=" +
                 aorl::rt::detail::instruction_set());
}

// Times each step of `policy` on the closed-loop inputs (reset after each pass) and reports the percentiles.
void time_steps(benchmark::State& state, aorl::rt::Policy& policy) {
  const std::vector<float>& in = closed_loop_inputs();
  std::vector<double> samples_us;
  samples_us.reserve(static_cast<std::size_t>(state.max_iterations));
  float command[2];
  std::size_t t = 0;
  for (auto _ : state) {
    const float* x = in.data() + 4 * t;
    const auto t0 = std::chrono::steady_clock::now();
    policy.step(x, x + 2, command);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(command);
    samples_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (++t == kFrames) {
      t = 0;
      policy.reset();
    }
  }
  report(state, samples_us);
}

void run_step_latency(benchmark::State& state, const aorl::rt::Options& options) {
  aorl::rt::Policy policy(model_for(state), options);
  time_steps(state, policy);
  label(state);
  if (options.supervise_limit > 0.0f) {
    const auto& c = policy.counters();
    state.counters["supervised_fraction"] = static_cast<double>(c.supervised) / static_cast<double>(c.steps);
  }
}

void BM_RtStepLatency(benchmark::State& state) { run_step_latency(state, {}); }

// The same with the supervisor on, its limit inside the range of the closed-loop inputs so that both branches run.
void BM_RtStepLatencySupervised(benchmark::State& state) {
  aorl::rt::Options options;
  options.supervise_limit = 0.5f;
  options.supervise_frames = 10;
  run_step_latency(state, options);
}

// The paper's network with the command integral and range(0) long-memory averages (0 or 3: tau = 10, 100, 1000
// frames, rdpg.input_memory), so that the averages' cost is a ratio of one run.
void BM_RtStepLatencyMemory(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  std::vector<std::uint32_t> memory{10, 100, 1000};
  memory.resize(n);
  aorl::rt::Policy policy(aorl::rt::random_model(2, 2, 64, 64, Gate::kHardSigmoidKeras, 1.0f, 42, 1, true, memory));
  time_steps(state, policy);
  state.SetLabel("lstm=64 fc=64 integral, " + std::to_string(n) + " averages, isa=" +
                 aorl::rt::detail::instruction_set());
}

void BM_RtStep(benchmark::State& state) {
  aorl::rt::Policy policy(model_for(state));
  const std::vector<float>& in = closed_loop_inputs();
  float command[2];
  std::size_t t = 0;
  for (auto _ : state) {
    const float* x = in.data() + 4 * t;
    policy.step(x, x + 2, command);
    benchmark::DoNotOptimize(command);
    benchmark::ClobberMemory();
    if (++t == kFrames) {
      t = 0;
      policy.reset();
    }
  }
  label(state);
}

void BM_RtCApiStepLatency(benchmark::State& state) {
  const auto bytes = aorl::rt::encode(model_for(state));
  aorl_rt_policy* policy = aorl_rt_open_memory(bytes.data(), bytes.size(), nullptr, nullptr, 0);
  const std::vector<float>& in = closed_loop_inputs();
  std::vector<double> samples_us;
  samples_us.reserve(static_cast<std::size_t>(state.max_iterations));
  float command[2];
  std::size_t t = 0;
  for (auto _ : state) {
    const float* x = in.data() + 4 * t;
    const auto t0 = std::chrono::steady_clock::now();
    aorl_rt_step(policy, x, x + 2, command);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(command);
    samples_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (++t == kFrames) {
      t = 0;
      aorl_rt_reset(policy);
    }
  }
  aorl_rt_close(policy);
  report(state, samples_us);
  label(state);
}

// The same step with the caches cold: between steps (untimed) a 4 MiB buffer is rewritten, which evicts the
// weights from L1 and L2 as the rest of a real-time controller's frame would.
void BM_RtStepLatencyColdCache(benchmark::State& state) {
  aorl::rt::Policy policy(model_for(state));
  const std::vector<float>& in = closed_loop_inputs();
  std::vector<double> samples_us;
  samples_us.reserve(static_cast<std::size_t>(state.max_iterations));
  std::vector<std::uint64_t> evict((4u << 20) / sizeof(std::uint64_t), 1);
  float command[2];
  std::size_t t = 0;
  for (auto _ : state) {
    for (auto& v : evict) v += 1;
    benchmark::DoNotOptimize(evict.data());
    benchmark::ClobberMemory();
    const float* x = in.data() + 4 * t;
    const auto t0 = std::chrono::steady_clock::now();
    policy.step(x, x + 2, command);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(command);
    samples_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (++t == kFrames) {
      t = 0;
      policy.reset();
    }
  }
  report(state, samples_us);
  label(state);
}

// A control for the tail: a busy wait of state.range(0) ns, timed the same way. It does no memory work, so any
// sample much longer than the wait is time the operating system or the hypervisor took from the thread; its
// percentiles are what this machine adds to any computation of that duration.
void BM_SpinControl(benchmark::State& state) {
  const auto window = std::chrono::nanoseconds(state.range(0));
  std::vector<double> samples_us;
  samples_us.reserve(static_cast<std::size_t>(state.max_iterations));
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto t1 = t0;
    while (t1 - t0 < window) t1 = std::chrono::steady_clock::now();
    samples_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  report(state, samples_us);
}

// Arguments: LSTM width, FC width, gate (0 Keras hard sigmoid, 1 torch hard sigmoid, 2 sigmoid).
void paper_and_gates(benchmark::internal::Benchmark* b) {
  b->ArgNames({"lstm", "fc", "gate"});
  for (int gate : {0, 1, 2}) b->Args({64, 64, gate});
}
void width_sweep(benchmark::internal::Benchmark* b) {
  b->ArgNames({"lstm", "fc", "gate"});
  for (int lstm : {32, 64, 128, 256}) b->Args({lstm, 64, 0});
}

constexpr int kTimedSteps = 200000;  // per run: p99.9 rests on 200 samples

}  // namespace

BENCHMARK(BM_RtStepLatency)->Apply(paper_and_gates)->Iterations(kTimedSteps);
BENCHMARK(BM_RtStepLatencyMemory)->Arg(0)->Arg(3)->ArgName("averages")->Iterations(kTimedSteps);
BENCHMARK(BM_RtStepLatencySupervised)->Args({64, 64, 0})->ArgNames({"lstm", "fc", "gate"})->Iterations(kTimedSteps);
BENCHMARK(BM_RtStepLatency)->Name("BM_RtStepLatencyWidth")->Apply(width_sweep)->Iterations(kTimedSteps);
BENCHMARK(BM_RtStep)->Apply(width_sweep);
BENCHMARK(BM_RtStepLatencyColdCache)->Args({64, 64, 0})->ArgNames({"lstm", "fc", "gate"})->Iterations(20000);
BENCHMARK(BM_SpinControl)->Arg(900)->ArgName("ns")->Iterations(kTimedSteps);
BENCHMARK(BM_RtCApiStepLatency)->Args({64, 64, 0})->ArgNames({"lstm", "fc", "gate"})->Iterations(kTimedSteps);

BENCHMARK_MAIN();
