// What the EHSS tests ask of a run's identified parameters: one by name, and the check that an
// estimate identifies its parameter (its truth within ±3σ, no estimate on its bound).
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/scenarios/ehss_run_result.hpp"

namespace backstep::scenarios::test {

/// The estimate named `name` ("b2", "theta6", ...), or nullptr when the run has none.
inline const EhssEstimateSummary* find_estimate(const std::vector<EhssEstimateSummary>& estimates,
                                                const std::string& name) {
  for (const EhssEstimateSummary& e : estimates)
    if (e.name == name) return &e;
  return nullptr;
}

/// Expects no estimate on its bound, and `name`'s truth within ±3σ of its estimate.
inline void expect_identified_within_3_sigma(const std::vector<EhssEstimateSummary>& estimates,
                                             const std::string& name) {
  for (const EhssEstimateSummary& e : estimates) EXPECT_FALSE(e.at_bound) << e.name;
  const EhssEstimateSummary* e = find_estimate(estimates, name);
  ASSERT_NE(e, nullptr) << "no " << name << " estimate";
  EXPECT_LE(std::abs(e->value - e->truth), 3.0 * e->sd) << e->value << " ± " << e->sd << " for " << e->truth;
}

}  // namespace backstep::scenarios::test
