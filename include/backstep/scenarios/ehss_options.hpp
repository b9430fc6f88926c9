// The options of one EHSS run as the Python package takes them (its keyword arguments: the
// scenario schema's fields), and their validation into an EhssScenario.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "backstep/scenarios/ehss_scenario.hpp"

namespace backstep::scenarios {

/// A front end's value of one scenario field (a Python keyword argument): a number, an
/// integer, true / false, a text (as the field's flag reads it: "100,100,50,50,50", "on",
/// "x_L,P_L"), numbers, or names.
using EhssFieldInput =
    std::variant<bool, long long, double, std::string, std::vector<double>, std::vector<std::string>>;

/// One run's options: the scenario fields given (each by its Python keyword, the flag with
/// '_'; every other field keeps its default) and what the run asks beyond its scenario.
struct EhssRunOptions {
  std::vector<std::pair<std::string, EhssFieldInput>> fields;  ///< keyword and value, in order
  long long max_rows = kDefaultMaxRows;        ///< refuse a run that would produce more rows
  long long max_samples = kDefaultMaxSamples;  ///< refuse a sampled run of more samples
  bool modes = false;                          ///< linearize the continuous loop every 10 ms
};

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

/// The scenario these options describe. Throws EhssOptionError naming the first bad option
/// by its flag without the dashes ("output-step"): a keyword that names no field, a value of
/// the wrong kind, a value the field's text or rule refuses (ehss_scenario_schema.hpp), then
/// how the fields combine, judged as ehss_sim judges it: find_row_limit_problem ("max-rows"),
/// find_sample_limit_problem ("max-samples"), find_ehss_scenario_problem (its field's flag).
EhssScenario ehss_scenario_from_options(const EhssRunOptions& options);

}  // namespace backstep::scenarios
