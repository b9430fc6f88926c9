// Cost of one controller step against the order n on a chain of integrators with one unknown
// parameter per step (test::ParametricChain<n>), same state and gains, n = 2..8:
//   BM_ChainStep_Dual/n       TuningFunctionController (nested forward-mode duals)
//   BM_ChainStep_Generated/n  codegen::GeneratedController over the law generated at build time
//                             (backstep_generate_controller in bench/CMakeLists.txt)
//   BM_ChainStep_Casadi/n     the law on CasADi SX, C code generated at build time
//                             (bench/peer/generate_casadi_chain_peer.py), gcc -O3 -march=native
// Every step includes y_r..y_r^(n) of the sine reference, as the controllers compute them.
//
// The dual path's recursion nests level K's duals inside level K+1's, so its working set grows
// geometrically with n (above 1 MiB it is on the heap, once per thread): its timing loop runs on
// a thread whose 256 MiB stack is filled with a pattern first, and the counter stack_bytes
// reports how much of it the step overwrote.
#include <array>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <stdexcept>

#include <sys/mman.h>
#include <pthread.h>

#include <benchmark/benchmark.h>

#include "backstep/codegen/generated_controller.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"
#include "heap_counter.hpp"
#include "test_plants.hpp"

#include "Chain2Law.hpp"
#include "Chain3Law.hpp"
#include "Chain4Law.hpp"
#include "Chain5Law.hpp"
#include "Chain6Law.hpp"
#include "Chain7Law.hpp"
#include "Chain8Law.hpp"

#if BACKSTEP_HAVE_CASADI_PEER
#include "chain2_casadi_peer.h"
#include "chain3_casadi_peer.h"
#include "chain4_casadi_peer.h"
#include "chain5_casadi_peer.h"
#include "chain6_casadi_peer.h"
#include "chain7_casadi_peer.h"
#include "chain8_casadi_peer.h"
#endif

namespace backstep::bench {
namespace {

constexpr int kSmallestChain = 2;
constexpr int kLargestChain = 8;
constexpr std::size_t kChainStackBytes = std::size_t{256} << 20;  // room for the dual path's stack at any n
constexpr unsigned char kStackPattern = 0xA5;

// Runs body() to completion on a fresh thread with a stack of `bytes` painted with a pattern;
// rethrows what it threw; returns how many bytes of the stack were written.
template <class Body>
std::size_t run_on_large_stack(std::size_t bytes, Body& body) {
  void* stack = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (stack == MAP_FAILED) throw std::runtime_error("cannot map a large stack");
  const std::size_t painted = bytes;
  unsigned char* base = static_cast<unsigned char*>(stack);
  std::memset(base + bytes - painted, kStackPattern, painted);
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
  pthread_attr_setstack(&attributes, stack, bytes);
  pthread_t thread;
  const int created = pthread_create(&thread, &attributes, trampoline, &task);
  pthread_attr_destroy(&attributes);
  if (created != 0) {
    munmap(stack, bytes);
    throw std::runtime_error("cannot create a thread with a large stack");
  }
  pthread_join(thread, nullptr);
  std::size_t untouched = 0;
  while (untouched < painted && base[bytes - painted + untouched] == kStackPattern) ++untouched;
  munmap(stack, bytes);
  if (task.error) std::rethrow_exception(task.error);
  return painted - untouched;
}

// The benchmark's operating point: x_i = 0.1 (i+1), Θ̂ = 0.5, t = 0.3, c = 1, Γ = I.
template <class Controller>
struct ChainCase {
  typename Controller::Gains gains;
  typename Controller::StateVector x;
  typename Controller::ThetaVector theta_hat = Controller::ThetaVector::Constant(0.5);
  typename Controller::RhoVector rho_hat;
  double t = 0.3;
  ChainCase() {
    gains.c.setOnes();
    gains.Gamma.setIdentity();
    gains.gamma.setZero();  // r = 0: no unknown virtual-control coefficients
    for (int i = 0; i < Controller::n; ++i) x(i) = 0.1 * (i + 1);
  }
};

const SineReference kReference{1.0, 1.0, 0.0, 0.0};

template <class Controller>
void time_controller(benchmark::State& state, const Controller& controller, ChainCase<Controller>& c) {
  typename Controller::Output out;
  // The first call allocates the dual path's working set where it is too large for the stack
  // (once per thread; TuningFunctionController::kStackWorkBytes).
  controller.evaluate(c.x, c.theta_hat, c.rho_hat, c.t, out);
  const std::uint64_t allocations_before = heap_allocations();
  for (auto _ : state) {
    benchmark::DoNotOptimize(c.x);
    benchmark::DoNotOptimize(c.theta_hat);
    benchmark::DoNotOptimize(c.t);
    controller.evaluate(c.x, c.theta_hat, c.rho_hat, c.t, out);
    benchmark::DoNotOptimize(out);
  }
  report_heap_allocations_per_step(state, allocations_before);
}

template <int N>
void dual_step(benchmark::State& state) {
  using Controller = TuningFunctionController<test::ParametricChain<N>, SineReference>;
  ChainCase<Controller> c;
  const Controller controller(test::ParametricChain<N>{}, kReference, c.gains);
  auto timing_loop = [&] { time_controller(state, controller, c); };
  state.counters["stack_bytes"] = static_cast<double>(run_on_large_stack(kChainStackBytes, timing_loop));
}

template <int N> struct ChainLaw;
template <> struct ChainLaw<2> { using type = backstep_generated::Chain2Law; };
template <> struct ChainLaw<3> { using type = backstep_generated::Chain3Law; };
template <> struct ChainLaw<4> { using type = backstep_generated::Chain4Law; };
template <> struct ChainLaw<5> { using type = backstep_generated::Chain5Law; };
template <> struct ChainLaw<6> { using type = backstep_generated::Chain6Law; };
template <> struct ChainLaw<7> { using type = backstep_generated::Chain7Law; };
template <> struct ChainLaw<8> { using type = backstep_generated::Chain8Law; };

template <int N>
void generated_step(benchmark::State& state) {
  using Law = typename ChainLaw<N>::type;
  using Controller = codegen::GeneratedController<Law, test::ParametricChain<N>, SineReference>;
  ChainCase<Controller> c;
  const Controller controller(test::ParametricChain<N>{}, kReference, c.gains);
  time_controller(state, controller, c);
  state.counters["operations"] = static_cast<double>(Law::kOperations);
}

#if BACKSTEP_HAVE_CASADI_PEER
constexpr long long at_least_one(long long size) { return size > 0 ? size : 1; }

template <int N> struct ChainPeer;
#define BACKSTEP_CHAIN_PEER(N)                                                                  \
  template <>                                                                                   \
  struct ChainPeer<N> {                                                                         \
    static constexpr long long kArg = at_least_one(chain##N##_law_casadi_SZ_ARG);               \
    static constexpr long long kRes = at_least_one(chain##N##_law_casadi_SZ_RES);               \
    static constexpr long long kIw = at_least_one(chain##N##_law_casadi_SZ_IW);                 \
    static constexpr long long kW = at_least_one(chain##N##_law_casadi_SZ_W);                   \
    static int call(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w) { \
      return chain##N##_law_casadi(arg, res, iw, w, 0);                                         \
    }                                                                                           \
  };
BACKSTEP_CHAIN_PEER(2)
BACKSTEP_CHAIN_PEER(3)
BACKSTEP_CHAIN_PEER(4)
BACKSTEP_CHAIN_PEER(5)
BACKSTEP_CHAIN_PEER(6)
BACKSTEP_CHAIN_PEER(7)
BACKSTEP_CHAIN_PEER(8)
#undef BACKSTEP_CHAIN_PEER

template <int N>
void casadi_step(benchmark::State& state) {
  using Peer = ChainPeer<N>;
  using Controller = TuningFunctionController<test::ParametricChain<N>, SineReference>;
  ChainCase<Controller> c;
  const typename Controller::StateVector c_gains = c.gains.c;
  const typename Controller::ThetaVector gamma_diagonal = c.gains.Gamma.diagonal();
  double u = 0.0;
  std::array<double, N> theta_hat_dot{}, z{};
  std::array<casadi_int, Peer::kIw> iw{};
  static thread_local std::array<casadi_real, Peer::kW> w{};  // thread_local: large at n = 8
  const std::uint64_t allocations_before = heap_allocations();
  for (auto _ : state) {
    benchmark::DoNotOptimize(c.x);
    benchmark::DoNotOptimize(c.theta_hat);
    benchmark::DoNotOptimize(c.t);
    const std::array<double, N + 1> yr = reference_derivatives<N>(kReference, c.t);
    const casadi_real* arg[Peer::kArg] = {c.x.data(), c.theta_hat.data(), yr.data(), c_gains.data(),
                                          gamma_diagonal.data()};
    casadi_real* res[Peer::kRes] = {&u, theta_hat_dot.data(), nullptr, z.data()};
    if (Peer::call(arg, res, iw.data(), w.data()) != 0) state.SkipWithError("the CasADi peer failed");
    benchmark::DoNotOptimize(u);
    benchmark::DoNotOptimize(theta_hat_dot);
    benchmark::DoNotOptimize(z);
  }
  report_heap_allocations_per_step(state, allocations_before);
}
#endif

enum class Path { dual, generated, casadi };

template <Path P, int N>
void dispatch(benchmark::State& state) {
  if constexpr (N <= kLargestChain) {
    if (state.range(0) != N) return dispatch<P, N + 1>(state);
    if constexpr (P == Path::dual) {
      dual_step<N>(state);
    } else if constexpr (P == Path::generated) {
      generated_step<N>(state);
    } else {
#if BACKSTEP_HAVE_CASADI_PEER
      casadi_step<N>(state);
#else
      state.SkipWithError("CasADi was not importable by python3 at configure time (no peer)");
#endif
    }
  } else {
    state.SkipWithError("chain order outside the compiled range");
  }
}

void BM_ChainStep_Dual(benchmark::State& state) { dispatch<Path::dual, kSmallestChain>(state); }
void BM_ChainStep_Generated(benchmark::State& state) { dispatch<Path::generated, kSmallestChain>(state); }
void BM_ChainStep_Casadi(benchmark::State& state) { dispatch<Path::casadi, kSmallestChain>(state); }
BENCHMARK(BM_ChainStep_Dual)->DenseRange(kSmallestChain, kLargestChain);
BENCHMARK(BM_ChainStep_Generated)->DenseRange(kSmallestChain, kLargestChain);
BENCHMARK(BM_ChainStep_Casadi)->DenseRange(kSmallestChain, kLargestChain);

}  // namespace
}  // namespace backstep::bench
