// Questions about an EHSS scenario the rules and the run's assembly both ask (a private header of
// backstep::ehss_simulation).
#pragma once

#include <algorithm>
#include <array>

#include "backstep/scenarios/ehss_simulation.hpp"

namespace backstep::scenarios::runner {

/// Does the scenario run the modular design (the tuning-function controller, design modular)?
inline bool runs_modular(const EhssScenario& s) {
  return s.design == EhssDesign::modular && s.controller_kind == EhssControllerKind::tuning_functions;
}

/// Does the modular design's identifier read a second conversion of the sensors of its own?
inline bool identifier_reads_separately(const EhssScenario& s) {
  return runs_modular(s) && s.sampling.sampled() && s.modular.identifier_reading == EhssIdentifierReading::separate;
}

/// Does every state have a sensor?
inline bool every_sensor(const std::array<bool, 5>& sensors) {
  return std::all_of(sensors.begin(), sensors.end(), [](bool measured) { return measured; });
}

}  // namespace backstep::scenarios::runner
