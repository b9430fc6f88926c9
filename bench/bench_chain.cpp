// Cost of the generic dual-number controller against the order n: a chain of integrators with one
// unknown parameter per step (test::ParametricChain<n>), BM_ChainStep_Dual/n for n = 2..8.
//
// α_K reads 2K+1 variables, and level K is evaluated on nested duals over exactly those at every
// layer, so the deepest level of an order-n controller is a nest of depth n-1 over 3 variables.
// The cost still grows geometrically with n (the nested forward mode recomputes the symmetric
// higher derivatives), and so does the stack: the timing loop runs on a thread with a 1 GiB
// stack (reserved, touched only as deep as the recursion goes). Compile time stays ~10 s per n.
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
constexpr int kLargestChain = 8;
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
