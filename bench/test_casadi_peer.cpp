// The CasADi peer (bench/peer/generate_casadi_peer.py) computes what our code computes:
//   the law equals ehss::FastController and the generic dual-number controller;
//   the closed-loop RHS equals sim::ClosedLoop::rhs of the sine case, on every orifice branch;
//   the exact Jacobian matches central differences of our RHS;
// and the C++ rebuild of the sine case that these comparisons use (ehss_sine_case.hpp) is the
// loop run_ehss_simulation integrates. Differences are judged relative to
// max(|value|, RMS of that output over the samples), as in test_ehss.cpp: the law is a sum of
// cancelling terms, so a bare relative error near a small value would measure the cancellation.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/sim/cvode_integrator.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/simulate.hpp"
#include "backstep/sim/trace.hpp"
#include "casadi_peer.hpp"
#include "ehss_sine_case.hpp"

namespace backstep::bench {
namespace {

constexpr double kTolerance = 1e-12;

// Worst |candidate - reference| / max(|reference|, RMS_k(reference)) over samples and outputs k.
template <std::size_t K>
double worst_scaled_difference(const std::vector<std::array<double, K>>& reference,
                               const std::vector<std::array<double, K>>& candidate) {
  std::array<double, K> mean_square{};
  for (const auto& r : reference)
    for (std::size_t k = 0; k < K; ++k) mean_square[k] += r[k] * r[k] / reference.size();
  double worst = 0.0;
  for (std::size_t s = 0; s < reference.size(); ++s) {
    for (std::size_t k = 0; k < K; ++k) {
      if (!std::isfinite(candidate[s][k])) return std::numeric_limits<double>::infinity();
      const double scale = std::max(std::abs(reference[s][k]), std::sqrt(mean_square[k]));
      const double difference = std::abs(candidate[s][k] - reference[s][k]);
      worst = std::max(worst, scale > 0.0 ? difference / scale : difference);
    }
  }
  return worst;
}

void record(const char* name, double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", value);
  ::testing::Test::RecordProperty(name, text);
  std::printf("  %s = %s\n", name, text);
}

// ---- the law ----

constexpr int kLawOutputs = 17;  // [u, dΘ̂/dt (8), dϱ̂/dt (3), z (5)]
using LawOutputs = std::array<double, kLawOutputs>;

LawOutputs flatten(const FastController::Output& o) {
  LawOutputs f{};
  f[0] = o.u;
  for (int j = 0; j < 8; ++j) f[1 + j] = o.theta_hat_dot(j);
  for (int k = 0; k < 3; ++k) f[9 + k] = o.rho_hat_dot(k);
  for (int i = 0; i < 5; ++i) f[12 + i] = o.z(i);
  return f;
}

// Parameter: the reference, "Step" (the 6th-order filtered step) or "Sine".
class CasadiPeerLaw : public ::testing::TestWithParam<std::string> {};

TEST_P(CasadiPeerLaw, EqualsClosedFormAndDualNumbersAtRandomStates) {
  const bool step = GetParam() == "Step";
  const EhssSineCase ehss;
  const AnyReference reference = step ? AnyReference(FilteredStepReference(1.0, 52.3, 6))
                                      : ehss.reference;
  std::mt19937_64 rng(step ? 17 : 18);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // Random gains too, so that no coefficient of the law hides behind a default.
  FastController::Gains gains = ehss.gains;
  for (int i = 0; i < 5; ++i) gains.c(i) *= 1.0 + 0.5 * u(rng);
  for (int j = 0; j < 8; ++j) gains.Gamma(j, j) *= 1.0 + 0.5 * u(rng);
  for (int k = 0; k < 3; ++k) gains.gamma(k) *= 1.0 + 0.5 * u(rng);
  const FastController fast(ehss.model, reference, gains);
  const GenericEhssController generic(ehss.model, reference, gains);
  const casadi_peer::Controller peer(ehss.model, reference, gains);

  std::vector<LawOutputs> fast_outputs, generic_outputs, peer_outputs;
  for (int sample = 0; sample < 500; ++sample) {
    ControllerModel::State x;
    x << u(rng), 0.1 * u(rng), 0.3 * u(rng), u(rng), u(rng);
    FastController::ThetaVector theta_hat = ehss.nominal.extended_theta();
    for (int j = 0; j < 8; ++j) theta_hat(j) *= 1.0 + 0.3 * u(rng);
    FastController::RhoVector rho_hat = ehss.nominal.rho();
    for (int k = 0; k < 3; ++k) rho_hat(k) *= 1.0 + 0.3 * u(rng);
    const double t = step ? 0.5 * (1.0 + u(rng)) : 5.0 * (1.0 + u(rng));
    fast_outputs.push_back(flatten(fast.evaluate(x, theta_hat, rho_hat, t)));
    generic_outputs.push_back(flatten(generic.evaluate(x, theta_hat, rho_hat, t)));
    peer_outputs.push_back(flatten(peer.evaluate(x, theta_hat, rho_hat, t)));
  }
  const double versus_fast = worst_scaled_difference(fast_outputs, peer_outputs);
  const double versus_generic = worst_scaled_difference(generic_outputs, peer_outputs);
  record("worst_difference_to_FastController", versus_fast);
  record("worst_difference_to_TuningFunctionController", versus_generic);
  EXPECT_LE(versus_fast, kTolerance);
  EXPECT_LE(versus_generic, kTolerance);
}
INSTANTIATE_TEST_SUITE_P(References, CasadiPeerLaw, ::testing::Values("Step", "Sine"),
                         [](const auto& info) { return info.param; });

// ---- the closed loop ----

constexpr int kStates = SineClosedLoop::kStates;
using StateArray = std::array<double, kStates>;

// A closed-loop state in ClosedLoop's layout with the given physical load pressure and spool.
SineClosedLoop::Vector random_state(const EhssSineCase& ehss, std::mt19937_64& rng,
                                    double load_pressure_pa, double spool_m) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ehss::PhysicalState physical(0.1 * u(rng), 0.5 * u(rng), load_pressure_pa, spool_m,
                                     0.1 * u(rng));
  FastController::ThetaVector theta_hat = ehss.nominal.extended_theta();
  for (int j = 0; j < 8; ++j) theta_hat(j) *= 1.0 + 0.3 * u(rng);
  FastController::RhoVector rho_hat = ehss.nominal.rho();
  for (int k = 0; k < 3; ++k) rho_hat(k) *= 1.0 + 0.3 * u(rng);
  return ehss.loop.pack(ehss.model.to_model(physical), theta_hat, rho_hat, 1.0 + u(rng));
}

StateArray our_rhs(const EhssSineCase& ehss, double t, const SineClosedLoop::Vector& y) {
  SineClosedLoop::Vector ydot;
  EXPECT_TRUE(ehss.loop.rhs(t, y, ydot)) << ehss.loop.last_domain_error();
  StateArray out{};
  for (int i = 0; i < kStates; ++i) out[i] = ydot(i);
  return out;
}

StateArray peer_rhs(double t, const SineClosedLoop::Vector& y) {
  StateArray out{};
  casadi_peer::closed_loop_rhs(t, y.data(), out.data());
  return out;
}

TEST(CasadiPeerClosedLoop, RhsEqualsClosedLoopRhsOnEveryOrificeBranch) {
  const EhssSineCase ehss;
  const double Ps = ehss.scenario.plant_parameters.supply_pressure_pa;
  const double delta = 1e-4 * Ps;  // ehss::Plant's laminar band
  std::mt19937_64 rng(19);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  struct Region {
    const char* name;
    double pressure_center_pa, pressure_halfwidth_pa;
    double spool_sign;  // +1, -1, or 0 for either
  };
  // The controller needs P_L < P_s; the plant's cubic band and reversed flow are reached with
  // the spool negative and P_L near or below -P_s.
  const Region regions[] = {
      {"typical", 0.0, 5e6, 0.0},
      {"wide", -0.005 * Ps, 0.985 * Ps, 0.0},
      {"laminar band (x_v < 0, P_L ~ -P_s)", -Ps, delta, -1.0},
      {"reversed flow (x_v < 0, P_L < -P_s - delta)", -1.1 * Ps, 0.09 * Ps, -1.0},
  };
  for (const Region& region : regions) {
    std::vector<StateArray> ours, peer;
    for (int sample = 0; sample < 250; ++sample) {
      const double pressure = region.pressure_center_pa + region.pressure_halfwidth_pa * u(rng);
      double spool = 1e-3 * u(rng);
      if (region.spool_sign != 0.0) spool = region.spool_sign * std::abs(spool);
      const SineClosedLoop::Vector y = random_state(ehss, rng, pressure, spool);
      const double t = 5.0 * (1.0 + u(rng));
      ours.push_back(our_rhs(ehss, t, y));
      peer.push_back(peer_rhs(t, y));
    }
    const double worst = worst_scaled_difference(ours, peer);
    record((std::string("worst_rhs_difference ") + region.name).c_str(), worst);
    EXPECT_LE(worst, kTolerance) << region.name;
  }
}

TEST(CasadiPeerClosedLoop, ExactJacobianMatchesCentralDifferencesOfOurRhs) {
  const EhssSineCase ehss;
  std::mt19937_64 rng(20);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0.0;
  for (int sample = 0; sample < 20; ++sample) {
    SineClosedLoop::Vector y = random_state(ehss, rng, 5e6 * u(rng), 1e-3 * u(rng));
    const double t = 5.0 * (1.0 + u(rng));
    Eigen::Matrix<double, kStates, kStates> exact;
    casadi_peer::closed_loop_jacobian(t, y.data(), exact.data());
    Eigen::Matrix<double, kStates, kStates> differences;
    for (int j = 0; j < kStates; ++j) {
      const double h = 1e-6 * std::max(1.0, std::abs(y(j)));
      SineClosedLoop::Vector plus = y, minus = y;
      plus(j) += h;
      minus(j) -= h;
      const StateArray f_plus = our_rhs(ehss, t, plus), f_minus = our_rhs(ehss, t, minus);
      for (int i = 0; i < kStates; ++i) differences(i, j) = (f_plus[i] - f_minus[i]) / (2 * h);
    }
    // Each row against its largest entry: rows span many decades (the Q row is ~1e4).
    for (int i = 0; i < kStates; ++i) {
      const double row_scale = std::max(exact.row(i).cwiseAbs().maxCoeff(), 1e-300);
      worst = std::max(worst, (exact.row(i) - differences.row(i)).cwiseAbs().maxCoeff() / row_scale);
    }
  }
  record("worst_jacobian_vs_central_differences", worst);
  EXPECT_LE(worst, 1e-6);
}

// ---- the rebuild is the simulator's loop ----

TEST(CasadiPeerClosedLoop, RebuiltSineCaseReproducesRunEhssSimulation) {
  const EhssSineCase ehss;
  scenarios::EhssScenario scenario = ehss.scenario;
  scenario.simulation.duration_s = 0.5;
  sim::MemoryTrace trace;
  const scenarios::EhssRunResult reference = scenarios::run_ehss_simulation(scenario, trace);
  ASSERT_TRUE(reference.outcome.completed) << reference.outcome.failure;

  std::vector<double> positions;
  const double length = ehss.model.scaling().length_m;
  const sim::SimulationOutcome rebuilt =
      sim::simulate(ehss.loop, ehss.initial_state(), scenario.simulation,
                    [&](double, const auto& y) { positions.push_back(y(0) * length); });
  ASSERT_TRUE(rebuilt.completed) << rebuilt.failure;
  ASSERT_EQ(positions.size(), trace.rows().size());
  const std::size_t x_column = trace.column("x_L");
  double worst = 0.0, scale = 0.0;
  for (std::size_t k = 0; k < positions.size(); ++k) {
    worst = std::max(worst, std::abs(positions[k] - trace.rows()[k][x_column]));
    scale = std::max(scale, std::abs(trace.rows()[k][x_column]));
  }
  record("worst_x_L_difference_over_max_x_L", worst / scale);
  EXPECT_LE(worst, kTolerance * scale);
  EXPECT_EQ(rebuilt.statistics.steps, reference.outcome.statistics.steps);
}

TEST(CasadiPeerClosedLoop, PeerSimulationFollowsOursWithinTheTolerances) {
  // 1 s of the sine case: our loop (difference quotients) and the peer (exact Jacobian) take
  // different steps, so they agree to the integration tolerances, not to rounding.
  const EhssSineCase ehss;
  sim::SimulationOptions options = ehss.scenario.simulation;
  options.duration_s = 1.0;
  std::vector<double> ours;
  const double length = ehss.model.scaling().length_m;
  const sim::SimulationOutcome outcome = sim::simulate(
      ehss.loop, ehss.initial_state(), options,
      [&](double, const auto& y) { ours.push_back(y(0) * length); });
  ASSERT_TRUE(outcome.completed) << outcome.failure;

  auto rhs = [](double t, const auto& y, auto& ydot) {
    casadi_peer::closed_loop_rhs(t, y.data(), ydot.data());
    return true;
  };
  auto jacobian = [](double t, const auto& y, const auto&, auto& J) {
    casadi_peer::closed_loop_jacobian(t, y.data(), J.data());
    return true;
  };
  SineClosedLoop::Vector y = ehss.initial_state();
  auto integrator = sim::make_cvode_integrator<kStates>(rhs, jacobian, 0.0, y, options.cvode);
  double worst = 0.0, scale = 0.0;
  for (long k = 1; k <= options.intervals(); ++k) {
    integrator.advance_to(options.output_time(k), y);
    worst = std::max(worst, std::abs(y(0) * length - ours[k]));
    scale = std::max(scale, std::abs(ours[k]));
  }
  record("worst_peer_trajectory_x_L_difference_over_max_x_L", worst / scale);
  EXPECT_LE(worst, 1e-5 * scale);
}

}  // namespace
}  // namespace backstep::bench
