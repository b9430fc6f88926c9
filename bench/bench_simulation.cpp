// The full 10 s sine case (17-state closed loop, CVODE BDF, dense linear solver, rtol 1e-8,
// atol 1e-10, 1 ms output grid):
//   Ours               run_ehss_simulation: FastController, difference-quotient Jacobian,
//                      every output row evaluated (controller, Lyapunov function) and discarded
//   CasadiPeer         the CasADi-generated closed-loop RHS and its exact Jacobian, on the same
//                      CvodeIntegrator with the same options and initial state
//   CasadiPeerDQ       the CasADi RHS with difference quotients, as ours: separates what the
//                      generated code gains from what the exact Jacobian gains
//   Continuous_Gamma0  run_ehss_simulation with γ = 0 (no adaptation): the continuous
//                      reference of the same law as the sampled runs
//   Sampled/<Hz>/<cvode>  run_ehss_simulation of the modular design (the one a drive runs)
//                      sampled at 5 or 20 kHz with the default sensor noise: its identifier,
//                      Kalman filter and dual-number law at every sample; between samples the
//                      5-state plant under the held command, integrated by ARKODE's explicit
//                      Runge–Kutta method (cvode:0, the default) or CVODE's BDF (cvode:1)
// Counters: the integrator's steps, RHS and Jacobian evaluations, final x_L (m) and its difference to a
// converged run of the same scenario (rtol 1e-12), to compare accuracy. The 10 s trajectory is
// sensitive to rounding: the same loop compiled with and without -march=native ends ~8e-7 m
// apart at rtol 1e-8, so differences of that size are integration error, not a disagreement of
// the implementations.
#include <cstddef>
#include <cstdint>
#include <map>
#include <tuple>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>

#include "backstep/sim/cvode_integrator.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/trace.hpp"
#include "ehss_sine_case.hpp"
#include "heap_counter.hpp"

#if BACKSTEP_HAVE_CASADI_PEER
#include "casadi_peer.hpp"
#endif

namespace backstep::bench {
namespace {

// A run takes ~0.5 s (continuous γ = 0: ~40 ms; modular sampled at 5 / 20 kHz: ~2 / ~6 s): 5
// repetitions of 2 runs. scripts/bench.sh interleaves the repetitions of all benchmarks at
// random, so that a noisy stretch of the machine falls on ours and the peer's alike.
constexpr int kSimulationRunsPerRepetition = 2;
constexpr int kSimulationRepetitions = 5;

// Discards the rows, keeping only the last x_L.
class FinalPositionSink final : public sim::TraceSink {
 public:
  void header(const std::vector<std::string>& columns) override {
    for (std::size_t i = 0; i < columns.size(); ++i)
      if (columns[i] == "x_L") position_column_ = i;
  }
  void row(const std::vector<double>& values) override {
    final_position_m_ = values[position_column_];
  }
  double final_position_m() const { return final_position_m_; }

 private:
  std::size_t position_column_ = 0;
  double final_position_m_ = 0.0;
};

// The sine case with adaptation rate gamma and the controller sampled at sample_rate_hz
// (0: continuous, the thesis' setting); everything else as EhssScenario::defaults.
scenarios::EhssScenario sine_scenario(double gamma, double sample_rate_hz) {
  scenarios::EhssScenario scenario = scenarios::EhssScenario::defaults(scenarios::EhssCase::sine);
  scenario.gamma = gamma;
  scenario.sampling.sample_rate_hz = sample_rate_hz;
  return scenario;
}

// The sine case of the modular design sampled at sample_rate_hz with the default noise, the
// plant integrated between samples by `integrator`.
scenarios::EhssScenario modular_sine_scenario(double sample_rate_hz, sim::PieceIntegrator integrator) {
  scenarios::EhssScenario scenario = sine_scenario(/*gamma=*/1.0, sample_rate_hz);
  scenario.design = scenarios::EhssDesign::modular;
  scenario.sampling.noise = true;
  scenario.sampling.integrator = integrator;
  return scenario;
}

// x_L(10 s) of the scenario integrated with rtol 1e-12, atol 1e-14: the yardstick for the runs
// at rtol 1e-8 (for the default case the peer agrees to ~2e-10 m there). Computed once per
// (γ, sample rate, integrator), after the first timed run of a benchmark.
double converged_final_position_m(const scenarios::EhssScenario& timed) {
  static std::map<std::tuple<double, double, int>, double> positions;
  const std::tuple<double, double, int> key{timed.gamma, timed.sampling.sample_rate_hz,
                                            static_cast<int>(timed.sampling.integrator)};
  if (const auto found = positions.find(key); found != positions.end()) return found->second;
  scenarios::EhssScenario scenario = timed;
  scenario.simulation.cvode.relative_tolerance = 1e-12;
  scenario.simulation.cvode.absolute_tolerance = 1e-14;
  FinalPositionSink sink;
  const scenarios::EhssRunResult result = scenarios::run_ehss_simulation(scenario, sink);
  if (!result.outcome.completed)
    throw std::runtime_error("the converged sine run failed: " + result.outcome.failure);
  return positions[key] = sink.final_position_m();
}

void report_run(benchmark::State& state, const sim::CvodeStatistics& statistics,
                double final_position_m, std::uint64_t allocations,
                const scenarios::EhssScenario& scenario =
                    scenarios::EhssScenario::defaults(scenarios::EhssCase::sine)) {
  state.counters["integrator_steps"] = static_cast<double>(statistics.steps);
  state.counters["rhs_evals"] = static_cast<double>(statistics.total_rhs_calls());
  state.counters["jacobian_evals"] = static_cast<double>(statistics.jacobian_evaluations);
  state.counters["final_x_L_m"] = final_position_m;
  state.counters["final_x_L_error_m"] = final_position_m - converged_final_position_m(scenario);
  state.counters["heap_allocs_per_run"] =
      static_cast<double>(allocations) / static_cast<double>(state.iterations());
}

// Times run_ehss_simulation(scenario), the rows discarded.
void run_scenario_benchmark(benchmark::State& state, const scenarios::EhssScenario& scenario) {
  FinalPositionSink sink;
  scenarios::EhssRunResult result;
  const std::uint64_t allocations_before = heap_allocations();
  for (auto _ : state) {
    result = scenarios::run_ehss_simulation(scenario, sink);
    if (!result.outcome.completed) {
      state.SkipWithError(("the sine run failed: " + result.outcome.failure).c_str());
      return;
    }
  }
  const std::uint64_t allocations = heap_allocations() - allocations_before;
  state.counters["gamma"] = scenario.gamma;
  state.counters["sample_rate_hz"] = scenario.sampling.sample_rate_hz;
  report_run(state, result.outcome.statistics, sink.final_position_m(), allocations, scenario);
}

void BM_EhssSineSimulation_Ours(benchmark::State& state) {
  run_scenario_benchmark(state, scenarios::EhssScenario::defaults(scenarios::EhssCase::sine));
}
BENCHMARK(BM_EhssSineSimulation_Ours)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(kSimulationRunsPerRepetition)
    ->Repetitions(kSimulationRepetitions);

// The continuous reference of the sampled runs: the same law, γ = 0.
void BM_EhssSineSimulation_Continuous_Gamma0(benchmark::State& state) {
  run_scenario_benchmark(state, sine_scenario(/*gamma=*/0.0, /*sample_rate_hz=*/0.0));
}
BENCHMARK(BM_EhssSineSimulation_Continuous_Gamma0)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(kSimulationRunsPerRepetition)
    ->Repetitions(kSimulationRepetitions);

// The modular design sampled at state.range(0) Hz with noise; state.range(1): 1 = CVODE
// between samples, 0 = ARKODE.
void BM_EhssSineSimulation_Sampled(benchmark::State& state) {
  const auto integrator = state.range(1) == 1 ? sim::PieceIntegrator::cvode : sim::PieceIntegrator::arkode;
  run_scenario_benchmark(state, modular_sine_scenario(static_cast<double>(state.range(0)), integrator));
}
BENCHMARK(BM_EhssSineSimulation_Sampled)
    ->ArgsProduct({{5000, 20000}, {0, 1}})
    ->ArgNames({"hz", "cvode"})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(kSimulationRunsPerRepetition)
    ->Repetitions(kSimulationRepetitions);

#if BACKSTEP_HAVE_CASADI_PEER
struct PeerRun {
  sim::CvodeStatistics statistics;
  double final_position_m = 0.0;
};

// The sine case on the CasADi closed loop: simulate()'s output grid, ClosedLoop's initial state.
PeerRun run_casadi_peer(const EhssSineCase& ehss, bool exact_jacobian) {
  sim::SimulationOptions options = ehss.scenario.simulation;
  options.cvode.use_exact_jacobian = exact_jacobian;
  constexpr int N = casadi_peer::kClosedLoopStates;
  static_assert(N == SineClosedLoop::kStates, "the peer's state layout is ClosedLoop's");
  // Generic callbacks receive views of CVODE's own storage (no copies).
  auto rhs = [](double t, const auto& y, auto& ydot) {
    casadi_peer::closed_loop_rhs(t, y.data(), ydot.data());
    return true;  // outside the model's domain the RHS is NaN: CVODE retries, as with ours
  };
  auto jacobian = [](double t, const auto& y, const auto& /*ydot*/, auto& J) {
    casadi_peer::closed_loop_jacobian(t, y.data(), J.data());
    return true;
  };
  SineClosedLoop::Vector y = ehss.initial_state();
  auto integrator = sim::make_cvode_integrator<N>(rhs, jacobian, 0.0, y, options.cvode);
  const long intervals = options.intervals();
  for (long k = 1; k <= intervals; ++k) {
    integrator.advance_to(options.output_time(k), y);
    if (!y.allFinite()) throw std::runtime_error("the CasADi peer's state became non-finite");
  }
  const ehss::PhysicalState final_state = ehss.model.to_physical(y.head<5>());
  return {integrator.statistics(), final_state(0)};
}

void run_casadi_peer_benchmark(benchmark::State& state, bool exact_jacobian) {
  const EhssSineCase ehss;
  PeerRun run;
  const std::uint64_t allocations_before = heap_allocations();
  for (auto _ : state) {
    try {
      run = run_casadi_peer(ehss, exact_jacobian);
    } catch (const std::exception& error) {
      state.SkipWithError((std::string("the CasADi peer run failed: ") + error.what()).c_str());
      return;
    }
  }
  report_run(state, run.statistics, run.final_position_m, heap_allocations() - allocations_before);
}
#endif

void BM_EhssSineSimulation_CasadiPeer(benchmark::State& state) {
#if BACKSTEP_HAVE_CASADI_PEER
  run_casadi_peer_benchmark(state, /*exact_jacobian=*/true);
#else
  state.SkipWithError("CasADi not installed: python3 -m pip install casadi, then reconfigure");
#endif
}
BENCHMARK(BM_EhssSineSimulation_CasadiPeer)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(kSimulationRunsPerRepetition)
    ->Repetitions(kSimulationRepetitions);

void BM_EhssSineSimulation_CasadiPeerDQ(benchmark::State& state) {
#if BACKSTEP_HAVE_CASADI_PEER
  run_casadi_peer_benchmark(state, /*exact_jacobian=*/false);
#else
  state.SkipWithError("CasADi not installed: python3 -m pip install casadi, then reconfigure");
#endif
}
BENCHMARK(BM_EhssSineSimulation_CasadiPeerDQ)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(kSimulationRunsPerRepetition)
    ->Repetitions(kSimulationRepetitions);

}  // namespace
}  // namespace backstep::bench
