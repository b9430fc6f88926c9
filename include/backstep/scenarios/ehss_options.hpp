// The options of one EHSS run as a front end takes them (ehss_sim's flags, the Python
// package's keyword arguments), their defaults, and their validation into an EhssScenario.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "backstep/scenarios/ehss_simulation.hpp"

namespace backstep::sim {

/// One run's options with ehss_sim's defaults. Names of the options in errors are ehss_sim's
/// flags without the dashes ("output-step"); the Python package spells them with '_'.
struct EhssRunOptions {
  std::string reference_case = "step";     ///< "step" or "sine"
  std::optional<double> duration_s;        ///< simulated time (s); absent: 2 for step, 10 for sine
  std::vector<double> gains{100.0, 100.0, 50.0, 50.0, 50.0};  ///< c1..c5 (1/s)
  double gamma = 1.0;                      ///< adaptation rate factor; 0: no adaptation
  std::string plant = "real";              ///< "real" or "matched"
  std::string controller = "closed-form";  ///< "closed-form" or "dual"
  double relative_tolerance = 1e-8;        ///< CVODE rtol
  double absolute_tolerance = 1e-10;       ///< CVODE atol (per-unit states)
  double output_step_s = 1e-3;             ///< output grid step (s)
  long long max_steps = 500000;            ///< CVODE steps between two output times
  long long max_rows = kDefaultMaxRows;    ///< refuse a run that would produce more rows
  long long max_samples = kDefaultMaxSamples;  ///< refuse a sampled run of more samples
  double sample_rate_hz = 0.0;             ///< 0: continuous controller
  bool noise = false;                      ///< default sensor noise (sampled runs only)
  double noise_scale = 1.0;                ///< factor on the noise's σ
  std::uint64_t seed = 0;                  ///< of the sensor noise
  long long delay_samples = 0;             ///< computation delay of a sampled run (samples)
  std::optional<double> spool_limit_m;     ///< spool command saturation ±M (m); absent: none
  bool modes = false;                      ///< linearize the continuous loop every 10 ms
  std::string design = "thesis";           ///< "thesis", "robust" or "modular"
  std::string sensors = "x_L,P_L,x_v";     ///< the states a sampled controller reads, or "all"
  double position_resolution_m = 1e-6;     ///< position sensor resolution (m); 0: none
  std::string integrator = "arkode";       ///< between samples: "arkode" or "cvode"
  std::string estimates = "identified";    ///< "identified" or "true" (the modular design's oracle)
};

/// The sensor selection of a list such as "x_L,P_L,x_v" (names from ehss_sensor_names(), each
/// once) or "all". Throws std::invalid_argument saying what is wrong.
std::array<bool, 5> parse_ehss_sensors(const std::string& text);

/// Interval of the mode analysis when EhssRunOptions::modes is set (s).
constexpr double kModesInterval_s = 0.01;

/// A bad option: what() is "<option>: <why>", option() the option's name.
class EhssOptionError : public std::invalid_argument {
 public:
  EhssOptionError(const std::string& option, const std::string& why)
      : std::invalid_argument(option + ": " + why), option_(option) {}
  const std::string& option() const { return option_; }

 private:
  std::string option_;
};

/// The option that sets a scenario field named as find_ehss_scenario_problem names it
/// ("sampling.sample_rate_hz" → "sample-rate": ehss_sim's flag without the dashes, the Python
/// argument with '_'), or nullptr when no option sets that field.
const char* ehss_option_for_field(const std::string& field);

/// The scenario these options describe. Throws EhssOptionError for the first bad option. Each
/// option by itself is checked as ehss_sim's flag validators check it: membership, finite
/// numbers (a subnormal is out of range, as its text would be), positive or >= 0, integer
/// ranges, five gains, γ = 0 or within [kMinGamma, kMaxGamma]. How they combine is then judged
/// as ehss_sim judges it, by the library: find_row_limit_problem (named "max-rows"),
/// find_sample_limit_problem (named "max-samples"), then find_ehss_scenario_problem, its field
/// named by ehss_option_for_field.
EhssScenario ehss_scenario_from_options(const EhssRunOptions& options);

}  // namespace backstep::sim
