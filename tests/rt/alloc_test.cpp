// Proof that the real-time path does not allocate: this test executable replaces the C allocator entry points
// (every C++ operator new also ends in malloc) with counting wrappers around glibc's, and arms the count only around
// the calls under test.

#include <malloc.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "aorl/rt/aorl_rt.h"
#include "aorl/rt/controller.hpp"
#include "aorl/rt/model.hpp"
#include "aorl/rt/policy.hpp"
#include "../support/rt_print.hpp"

// AddressSanitizer owns the allocator: under it this file is empty (the normal build runs it).
#if !defined(__SANITIZE_ADDRESS__)

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}

namespace {

std::atomic<bool> g_armed{false};
void* volatile g_sink = nullptr;  // keeps the self-check's allocations from being optimised away
std::atomic<long> g_allocations{0};

void count() {
  if (g_armed.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace

extern "C" {
void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  count();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t alignment, std::size_t n) {
  count();
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) {
  count();
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  count();
  if (alignment % sizeof(void*) != 0 || (alignment & (alignment - 1)) != 0) return EINVAL;
  void* p = __libc_memalign(alignment, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}

namespace aorl::rt {
namespace {

// Counts the allocations made while `f` runs.
template <typename F>
long allocations_in(F&& f) {
  g_allocations = 0;
  g_armed = true;
  f();
  g_armed = false;
  return g_allocations.load();
}

TEST(RtNoAllocation, TheHookSeesAllocations) {
  // Without this the zero counts below would prove nothing.
  EXPECT_GE(allocations_in([] {
              std::vector<double> v(100);
              v.push_back(1.0);
              g_sink = v.data();
              g_sink = std::malloc(10);
              std::free(g_sink);
            }),
            2);
  EXPECT_GE(allocations_in([] {
              Eigen::VectorXf v = Eigen::VectorXf::Zero(64);
              g_sink = v.data();
            }),
            1);
}

class RtNoAllocationAt : public ::testing::TestWithParam<Gate> {};

TEST_P(RtNoAllocationAt, StepResetAndFallbacks) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (const Fallback fallback : {Fallback::kHoldLast, Fallback::kIntegrator, Fallback::kZero}) {
    Model m = random_model(2, 2, 64, 64, GetParam(), 1.0f, 1);
    Options o;
    o.fallback = fallback;
    o.command_limit = 0.5f;
    Policy policy(m, o);  // set-up may allocate
    float obs[2], prev[2] = {0.0f, 0.0f}, cmd[2];
    const long n = allocations_in([&] {
      for (int t = 0; t < 10000; ++t) {
        obs[0] = 0.7f * std::sin(0.01f * static_cast<float>(t));
        obs[1] = t % 997 == 0 ? nan : 0.5f * std::cos(0.013f * static_cast<float>(t));
        policy.step(obs, prev, cmd);
        prev[0] = cmd[0];
        prev[1] = cmd[1];
        if (t % 500 == 499) policy.reset();
      }
      policy.reset_counters();
    });
    EXPECT_EQ(n, 0) << to_string(fallback);
  }
}

INSTANTIATE_TEST_SUITE_P(Gates, RtNoAllocationAt,
                         ::testing::Values(Gate::kHardSigmoidKeras, Gate::kHardSigmoidTorch, Gate::kSigmoid));

TEST(RtNoAllocation, NonFiniteOutputPath) {
  Model m = random_model(2, 2, 8, 8, Gate::kHardSigmoidKeras, 1.0f, 2);
  m.w_input[0] = 3e38f;
  m.w_input[1] = -3e38f;
  Policy policy(m);
  const float huge[2] = {1e10f, 1e10f}, prev[2] = {0.0f, 0.0f};
  float cmd[2];
  Status s = Status::kOk;
  EXPECT_EQ(allocations_in([&] { s = policy.step(huge, prev, cmd); }), 0);
  EXPECT_EQ(s, Status::kNonFiniteOutput);
}

TEST(RtNoAllocation, WideNetworks) {
  for (const std::uint32_t lstm : {32u, 128u, 256u}) {
    Policy policy(random_model(2, 2, lstm, 64, Gate::kHardSigmoidKeras, 1.0f, 3));
    float obs[2] = {0.1f, -0.2f}, prev[2] = {0.0f, 0.0f}, cmd[2];
    EXPECT_EQ(allocations_in([&] {
                for (int t = 0; t < 1000; ++t) policy.step(obs, prev, cmd);
              }),
              0)
        << lstm;
  }
}

TEST(RtNoAllocation, CApiStep) {
  const auto bytes = encode(random_model(2, 2, 64, 64, Gate::kHardSigmoidKeras, 1.0f, 4));
  char error[256];
  aorl_rt_policy* p = aorl_rt_open_memory(bytes.data(), bytes.size(), nullptr, error, sizeof(error));
  ASSERT_NE(p, nullptr) << error;
  float obs[2] = {0.1f, -0.2f}, prev[2] = {0.0f, 0.0f}, cmd[2];
  aorl_rt_counters counters;
  EXPECT_EQ(allocations_in([&] {
              for (int t = 0; t < 1000; ++t) aorl_rt_step(p, obs, prev, cmd);
              aorl_rt_reset(p);
              aorl_rt_get_counters(p, &counters);
            }),
            0);
  EXPECT_EQ(counters.steps, 1000u);
  aorl_rt_close(p);
}

TEST(RtNoAllocation, ControllerAdapterAct) {
  PolicyController controller(random_model(2, 2, 64, 64, Gate::kHardSigmoidKeras, 1.0f, 5));
  Eigen::VectorXd obs(2), prev = Eigen::VectorXd::Zero(2), action(2);
  obs << 0.1, -0.3;
  EXPECT_EQ(allocations_in([&] {
              for (int t = 0; t < 1000; ++t) {
                controller.act(obs, prev, action);
                prev = action;
              }
              controller.reset();
            }),
            0);
}

}  // namespace
}  // namespace aorl::rt

#endif  // !__SANITIZE_ADDRESS__
