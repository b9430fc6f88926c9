// What the study's runs and tables share: the names of cases and sensors, the noise scales, how
// numbers are written. Private to src/scenarios/.
#pragma once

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

}  // namespace backstep::scenarios::study
