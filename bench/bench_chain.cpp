// Cost of the generic dual-number controller against the order n: a chain of integrators with one
// unknown parameter per step (test::ParametricChain<n>), BM_ChainStep_Dual/n for n = 2..7.
//
// α_K is differentiated by evaluating level K-1 on duals over the 2K+1 variables it reads, so
// the top level nests n-1 dual types of sizes 2k+2: one scalar is Π_k (2k+2) doubles, measured
// with g++ 12 -O3 -march=native:
//   n = 5:  0.19 ms per step
//   n = 6:  6 ms per step, 16-32 MB of stack (overflows the default 8 MB)
//   n = 7:  0.33 s per step, ~340 MB of stack
//   n = 8:  29 s per step, ~6.1 GB of stack: beyond any use, so the sweep stops at n = 7
// Compile time stays small (about 10 s per n). The timing loop runs on a thread with a 1 GiB
// stack (reserved, touched only as deep as the recursion goes).
#include <cstddef>
#include <exception>
#include <stdexcept>

#include <pthread.h>

#include <benchmark/benchmark.h>

#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"
#include "heap_counter.hpp"
#include "test_plants.hpp"

namespace backstep::bench {
namespace {

constexpr int kSmallestChain = 2;
constexpr int kLargestChain = 7;
constexpr std::size_t kChainStackBytes = std::size_t{1} << 30;

// Runs body() to completion on a fresh thread with a stack of `bytes`; rethrows what it threw.
template <class Body>
void run_on_large_stack(std::size_t bytes, Body& body) {
  struct Task {
    Body* body;
    std::exception_ptr error;
  } task{&body, nullptr};
  auto trampoline = [](void* argument) -> void* {
    Task& t = *static_cast<Task*>(argument);
    try {
      (*t.body)();
    } catch (...) {
      t.error = std::current_exception();
    }
    return nullptr;
  };
  pthread_attr_t attributes;
  pthread_attr_init(&attributes);
  pthread_attr_setstacksize(&attributes, bytes);
  pthread_t thread;
  const int created = pthread_create(&thread, &attributes, trampoline, &task);
  pthread_attr_destroy(&attributes);
  if (created != 0) throw std::runtime_error("cannot create a thread with a large stack");
  pthread_join(thread, nullptr);
  if (task.error) std::rethrow_exception(task.error);
}

template <int N>
void run_chain_steps(benchmark::State& state) {
  using Controller = TuningFunctionController<test::ParametricChain<N>, SineReference>;
  typename Controller::Gains gains;
  gains.c.setOnes();
  gains.Gamma.setIdentity();
  gains.gamma.setZero();  // r = 0: no unknown virtual-control coefficients
  const Controller controller(test::ParametricChain<N>{}, SineReference{1.0, 1.0, 0.0, 0.0},
                              gains);
  typename Controller::StateVector x;
  for (int i = 0; i < N; ++i) x(i) = 0.1 * (i + 1);
  typename Controller::ThetaVector theta_hat = Controller::ThetaVector::Constant(0.5);
  typename Controller::RhoVector rho_hat;
  double t = 0.3;
  typename Controller::Output out;

  auto timing_loop = [&] {
    const std::uint64_t allocations_before = heap_allocations();
    for (auto _ : state) {
      benchmark::DoNotOptimize(x);
      benchmark::DoNotOptimize(theta_hat);
      benchmark::DoNotOptimize(t);
      controller.evaluate(x, theta_hat, rho_hat, t, out);
      benchmark::DoNotOptimize(out);
    }
    report_heap_allocations_per_step(state, allocations_before);
  };
  run_on_large_stack(kChainStackBytes, timing_loop);
}

template <int N>
void dispatch_chain(benchmark::State& state) {
  if constexpr (N <= kLargestChain) {
    if (state.range(0) == N) return run_chain_steps<N>(state);
    return dispatch_chain<N + 1>(state);
  } else {
    state.SkipWithError("chain order outside the compiled range");
  }
}

void BM_ChainStep_Dual(benchmark::State& state) { dispatch_chain<kSmallestChain>(state); }
BENCHMARK(BM_ChainStep_Dual)->DenseRange(kSmallestChain, kLargestChain);

}  // namespace
}  // namespace backstep::bench
