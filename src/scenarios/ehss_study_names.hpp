// What the study's runs and tables share: the names of cases and sensors, the noise scales, how
// numbers are written. Private to src/scenarios/.
#pragma once

#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "backstep/scenarios/ehss_scenario.hpp"

namespace backstep::scenarios::study {

inline const char* case_name(EhssCase c) { return c == EhssCase::step ? "step" : "sine"; }

inline std::string format_number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

inline std::vector<double> noise_scales() { return {0.0, 0.1, 0.3, 1.0, 3.0}; }

// The sensor a one-channel noise run keeps noisy, or -1 for a run with every channel's.
inline int single_noisy_sensor(const EhssSampling& s) {
  int noisy = -1, count = 0;
  for (int i = 0; i < 5; ++i)
    if (s.noise_channel_scale[i] != 0.0) { noisy = i; ++count; }
  return count == 1 ? noisy : -1;
}

// The rig study's settings, in the order of its runs and of rig.md's rows: the name a run's
// `controller` holds, the row's label, and the setting whose median the row is measured against
// (the oracle with the same filter).
struct RigSetting {
  const char* name;
  const char* label;
  const char* oracle;
};
inline constexpr std::array<RigSetting, 6> kRigSettings{{{"adaptive", "modular", "oracle"},
                                                         {"non-adaptive", "modular, γ = 0", "oracle"},
                                                         {"oracle", "oracle", "oracle"},
                                                         {"identifying", "modular, set up to identify", "identifying-oracle"},
                                                         {"identifying-oracle", "oracle, that filter", "identifying-oracle"},
                                                         {"pid", "pid", "oracle"}}};

}  // namespace backstep::scenarios::study
