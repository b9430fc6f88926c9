#include "backstep/scenarios/ehss_options.hpp"

#include <algorithm>
#include <cfloat>
#include <charconv>
#include <cmath>
#include <climits>
#include <initializer_list>
#include <utility>

namespace backstep::sim {
namespace {

std::string text_of(double value) {
  char text[32];
  const auto result = std::to_chars(text, text + sizeof text, value);
  return std::string(text, result.ptr);
}

// A finite number that a decimal text could give without strtod's ERANGE (no subnormal).
void check_finite(const char* option, double value) {
  if (!std::isfinite(value)) throw EhssOptionError(option, "must be a finite number, got " + text_of(value));
  if (value != 0.0 && std::abs(value) < DBL_MIN)
    throw EhssOptionError(option, "is out of range, got " + text_of(value) + " (beyond what a double holds)");
}

void check_positive(const char* option, double value) {
  check_finite(option, value);
  if (!(value > 0.0)) throw EhssOptionError(option, "must be positive, got " + text_of(value));
}

void check_non_negative(const char* option, double value) {
  check_finite(option, value);
  if (!(value >= 0.0)) throw EhssOptionError(option, "must be >= 0, got " + text_of(value));
}

void check_integer(const char* option, long long value, long long lo, long long hi) {
  if (value >= lo && value <= hi) return;
  const std::string range = hi == LLONG_MAX ? "a positive integer"
                                            : "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
  throw EhssOptionError(option, "must be " + range + ", got " + std::to_string(value));
}

void check_member(const char* option, const std::string& value, std::initializer_list<const char*> choices) {
  std::string list;
  for (const char* choice : choices) {
    if (value == choice) return;
    list += (list.empty() ? "" : ", ") + std::string(choice);
  }
  throw EhssOptionError(option, "must be one of " + list + ", got '" + value + "'");
}

}  // namespace

std::array<bool, 5> parse_ehss_sensors(const std::string& text) {
  if (text == "all") return kEveryEhssSensor;
  const auto& names = ehss_sensor_names();
  std::string known;
  for (const char* name : names) known += (known.empty() ? "" : ",") + std::string(name);
  std::array<bool, 5> chosen{};
  std::size_t begin = 0;
  while (begin <= text.size()) {
    const std::size_t end = std::min(text.find(',', begin), text.size());
    const std::string name = text.substr(begin, end - begin);
    const auto found = std::find_if(names.begin(), names.end(), [&](const char* n) { return name == n; });
    if (found == names.end())
      throw std::invalid_argument("expected 'all' or names from " + known + " separated by commas, got '" + name +
                                  "' in '" + text + "'");
    const std::size_t index = static_cast<std::size_t>(found - names.begin());
    if (chosen[index]) throw std::invalid_argument("'" + name + "' is named twice in '" + text + "'");
    chosen[index] = true;
    begin = end + 1;
  }
  return chosen;
}

const char* ehss_option_for_field(const std::string& field) {
  static const std::pair<const char*, const char*> options[] = {
      {"controller.c", "gains"},
      {"controller.gamma", "gamma"},
      {"controller.design", "design"},
      {"controller.spool_command_limit_m", "spool-limit"},
      {"sampling.sample_rate_hz", "sample-rate"},
      {"sampling.noise", "noise"},
      {"sampling.noise_scale", "noise-scale"},
      {"sampling.delay_samples", "delay-samples"},
      {"sampling.seed", "seed"},
      {"sampling.sensors", "sensors"},
      {"sampling.position_resolution_m", "position-resolution"},
      {"sampling.integrator", "integrator"},
      {"controller.estimates", "estimates"},
      {"simulation.duration_s", "duration"},
      {"simulation.output_step_s", "output-step"},
      {"simulation.cvode.relative_tolerance", "rtol"},
      {"simulation.cvode.absolute_tolerance", "atol"},
      {"simulation.cvode.max_steps_per_output", "max-steps"},
      {"modes_interval_s", "modes"}};
  for (const auto& [name, option] : options)
    if (field == name) return option;
  return nullptr;
}

EhssScenario ehss_scenario_from_options(const EhssRunOptions& o) {
  // Each option by itself, as ehss_sim's validators check them while parsing.
  check_member("case", o.reference_case, {"step", "sine"});
  if (o.duration_s) check_positive("duration", *o.duration_s);
  if (o.gains.size() != 5)
    throw EhssOptionError("gains", "expected exactly 5 gains c1,...,c5, got " + std::to_string(o.gains.size()));
  for (double gain : o.gains) {
    check_finite("gains", gain);
    if (!(gain > 0.0)) throw EhssOptionError("gains", "every gain must be positive and finite, got " + text_of(gain));
  }
  check_finite("gamma", o.gamma);  // its range is the scenario's (find_ehss_scenario_problem)
  check_member("plant", o.plant, {"real", "matched"});
  check_member("controller", o.controller, {"closed-form", "dual"});
  check_member("integrator", o.integrator, {"arkode", "cvode"});
  check_positive("rtol", o.relative_tolerance);
  check_positive("atol", o.absolute_tolerance);
  check_positive("output-step", o.output_step_s);
  check_integer("max-steps", o.max_steps, 1, LONG_MAX);
  check_integer("max-rows", o.max_rows, 1, kMaxRowsLimit);
  check_integer("max-samples", o.max_samples, 1, kMaxSamplesLimit);
  check_non_negative("sample-rate", o.sample_rate_hz);
  check_non_negative("noise-scale", o.noise_scale);
  check_integer("delay-samples", o.delay_samples, 0, kMaxDelaySamples);
  check_member("design", o.design, {"thesis", "robust", "modular"});
  std::array<bool, 5> sensors{};
  try {
    sensors = parse_ehss_sensors(o.sensors);
  } catch (const std::invalid_argument& e) {
    throw EhssOptionError("sensors", e.what());
  }
  check_non_negative("position-resolution", o.position_resolution_m);
  check_member("estimates", o.estimates, {"identified", "true"});
  if (o.spool_limit_m) check_positive("spool-limit", *o.spool_limit_m);

  EhssScenario scenario = EhssScenario::defaults(o.reference_case == "step" ? EhssCase::step : EhssCase::sine);
  if (o.duration_s) scenario.simulation.duration_s = *o.duration_s;
  scenario.simulation.output_step_s = o.output_step_s;
  std::copy(o.gains.begin(), o.gains.end(), scenario.c.begin());
  scenario.gamma = o.gamma;
  scenario.plant = o.plant == "real" ? EhssPlantKind::real : EhssPlantKind::matched;
  scenario.controller_path = o.controller == "dual" ? ControllerPath::dual_numbers : ControllerPath::closed_form;
  scenario.simulation.cvode.relative_tolerance = o.relative_tolerance;
  scenario.simulation.cvode.absolute_tolerance = o.absolute_tolerance;
  scenario.simulation.cvode.max_steps_per_output = static_cast<long>(o.max_steps);
  scenario.sampling.sample_rate_hz = o.sample_rate_hz;
  scenario.sampling.noise = o.noise;
  scenario.sampling.noise_scale = o.noise_scale;
  scenario.sampling.seed = o.seed;
  scenario.sampling.delay_samples = static_cast<int>(o.delay_samples);
  scenario.spool_command_limit_m = o.spool_limit_m.value_or(0.0);
  scenario.design = o.design == "robust"    ? EhssDesign::robust
                    : o.design == "modular" ? EhssDesign::modular
                                            : EhssDesign::thesis;
  if (o.modes) scenario.modes_interval_s = kModesInterval_s;
  scenario.sampling.sensors = sensors;
  scenario.sampling.position_resolution_m = o.position_resolution_m;
  scenario.sampling.integrator = o.integrator == "cvode" ? PieceIntegrator::cvode : PieceIntegrator::arkode;
  scenario.estimates = o.estimates == "true" ? EhssEstimates::truth : EhssEstimates::identified;

  // Then how they combine, by the rules ehss_sim applies in the same order.
  if (const auto rows = find_row_limit_problem(scenario, o.max_rows)) throw EhssOptionError("max-rows", *rows);
  if (const auto samples = find_sample_limit_problem(scenario, o.max_samples))
    throw EhssOptionError("max-samples", *samples);
  if (const auto problem = find_ehss_scenario_problem(scenario)) {
    const char* option = ehss_option_for_field(problem->field);
    throw EhssOptionError(option != nullptr ? option : problem->field, problem->message);
  }
  return scenario;
}

}  // namespace backstep::sim
