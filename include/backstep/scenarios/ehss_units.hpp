// The sampled EHSS loop cut into its two units, the controller a drive runs and the rig it
// drives, each built from a scenario exactly as run_ehss_simulation builds its sampled loop: a
// master that steps both at the sample period (the FMUs of fmi/, a test) reproduces the trace
// of `ehss_sim --sample-rate` at the sample times. Compiled in src/ (backstep::ehss_simulation).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "backstep/ehss/parameters.hpp"
#include "backstep/scenarios/ehss_scenario.hpp"

namespace backstep::scenarios {

/// What the controller unit reports after a sample, in the trace's units and names.
struct EhssControllerReport {
  double reference_m = 0.0;          ///< y_r at the sample
  double applied_command_m = 0.0;    ///< u: what the plant receives from this sample on
  double computed_command_m = 0.0;   ///< u_computed: this sample's, before delay and limit
  std::array<double, 11> estimates{};  ///< theta1_hat .. b3_hat, rho2_hat, rho3_hat, rho5_hat
  /// The modular design's σ of ϑ = [θ1..θ6, b2, b3, b5], then b5_hat; 0 for the other designs.
  std::array<double, 10> identification{};
};

/// The scenario's sampled tuning-function controller (design thesis, robust or modular, the
/// path it names): its law, filter, identifier and the command's delay and limit.
class EhssControllerUnit {
 public:
  /// Throws std::invalid_argument "field: why" for a scenario find_ehss_scenario_problem
  /// refuses, one without a sample rate, or the PID baseline.
  explicit EhssControllerUnit(const EhssScenario& scenario);
  ~EhssControllerUnit();

  /// The sample at t = k h (k = 0, 1, ... in order): reads `measured` (SI: x_L m, v_L m/s,
  /// P_L Pa, x_v m, v_v m/s; the entries of states without a sensor are ignored). Throws
  /// std::runtime_error for a non-finite command, or a sample out of order.
  const EhssControllerReport& sample(double t, const ehss::PhysicalState& measured);
  const EhssControllerReport& report() const;
  double sample_period_s() const;

 private:
  struct Stack;
  std::unique_ptr<Stack> stack_;
};

/// The scenario's rig (real or matched plant), integrated one sample period at a time with the
/// command held, and its sensors (noise, resolution, seed).
class EhssPlantUnit {
 public:
  /// Throws std::invalid_argument "field: why" for a scenario find_ehss_scenario_problem
  /// refuses or one without a sample rate.
  explicit EhssPlantUnit(const EhssScenario& scenario);
  ~EhssPlantUnit();

  /// Integrates over [t, t + h] with the spool command `applied_command_m` (m) held, then
  /// measures. Throws std::runtime_error if the integrator fails (the state is then unchanged).
  void step(double applied_command_m);
  double time_s() const;
  const ehss::PhysicalState& state() const;     ///< SI
  const ehss::PhysicalState& measured() const;  ///< SI; NaN where no sensor
  const std::array<bool, 5>& sensors() const;
  double sample_period_s() const;

 private:
  struct Rig;
  std::unique_ptr<Rig> rig_;
};

}  // namespace backstep::scenarios
