// What the EHSS FMUs share: the scenario's fields as the FMU's parameters, named, described and
// checked by the scenario schema (the names are the scenario file's keys; an array's entries
// are key[1] .. key[n]), and the real inputs and outputs of a unit.
#pragma once

#include <string>
#include <vector>

#include "backstep/scenarios/ehss_scenario.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"
#include "backstep/fmi/slave.hpp"

namespace backstep::fmi {

/// A slave whose parameters are an EhssScenario's fields. The scenario is the step case's
/// defaults sampled at kDefaultSampleRateHz; the master's stop time and communication step
/// replace the file's duration and output step, which are not parameters.
class EhssScenarioSlave : public Slave {
 public:
  static constexpr double kDefaultSampleRateHz = 5000.0;

  EhssScenarioSlave();
  EhssScenarioSlave(const EhssScenarioSlave&) = delete;
  EhssScenarioSlave& operator=(const EhssScenarioSlave&) = delete;

 protected:
  const scenarios::EhssScenario& scenario() const { return scenario_; }
  /// The sample period the parameters give (s).
  double sample_period_s() const { return 1.0 / scenario_.sampling.sample_rate_hz; }
  /// Throws unless h is the sample period and t the next communication point `expected_t`.
  void check_step(double t, double h, double expected_t) const;


 private:
  void add_field(const scenarios::EhssField& field);

  scenarios::EhssScenario scenario_;
  std::vector<scenarios::EhssField> fields_;  // point into scenario_
};

/// Defines an EHSS FMU's model_info() and make_slave() (backstep/fmi/slave.hpp): its slave class, model
/// identifier and description; the default step is the default sample period.
#define BACKSTEP_EHSS_FMU(SlaveClass, identifier, description)                             \
  const ModelInfo& model_info() {                                                          \
    static const ModelInfo info{identifier, description,                                   \
                                1.0 / EhssScenarioSlave::kDefaultSampleRateHz};            \
    return info;                                                                           \
  }                                                                                        \
  std::unique_ptr<Slave> make_slave() { return std::make_unique<SlaveClass>(); }

}  // namespace backstep::fmi
