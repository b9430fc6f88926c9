#include "backstep/scenarios/ehss_options.hpp"

#include <algorithm>
#include <cfloat>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <initializer_list>

#include "backstep/ehss/model.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"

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

// γ > 0 must keep every entry of Γ = γ·diag(Θ_nom²) and γ_k = γ·ϱ_k,nom² a normal finite
// number: beyond that the library refuses Γ (overflow) or adaptation silently vanishes.
void check_gamma_range(const EhssScenario& scenario) {
  if (scenario.gamma == 0.0) return;
  const ehss::ControllerModel model(scenario.controller_nominal, ehss::Scaling{});
  const auto nominal = model.nominal_parameters();
  double lowest = 0.0, highest = DBL_MAX;
  for (const auto& squares : {Eigen::VectorXd(nominal.extended_theta().cwiseAbs2()),
                              Eigen::VectorXd(nominal.rho().cwiseAbs2())})
    for (Eigen::Index i = 0; i < squares.size(); ++i) {
      if (!(squares(i) > 0.0)) continue;
      lowest = std::max(lowest, DBL_MIN / squares(i));
      highest = std::min(highest, DBL_MAX / squares(i));
    }
  const auto gains = normalized_gains(scenario.c, scenario.gamma, nominal);
  bool normal = gains.Gamma.allFinite() && gains.gamma.allFinite();
  for (Eigen::Index i = 0; normal && i < gains.gamma.size(); ++i) normal = gains.gamma(i) >= DBL_MIN;
  for (Eigen::Index i = 0; normal && i < gains.Gamma.rows(); ++i) normal = gains.Gamma(i, i) >= DBL_MIN;
  if (normal) return;
  char text[200];
  std::snprintf(text, sizeof text,
                "must be 0 or from %.3g to %.3g (Γ = γ·Θ_nom² must stay a finite normal number), got %g",
                lowest, highest, scenario.gamma);
  throw EhssOptionError("gamma", text);
}

}  // namespace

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
  check_finite("gamma", o.gamma);
  if (o.gamma != 0.0 && !(o.gamma >= kMinGamma && o.gamma <= kMaxGamma))
    throw EhssOptionError("gamma", "must be 0 or from " + text_of(kMinGamma) + " to " + text_of(kMaxGamma) +
                                       ", got " + text_of(o.gamma));
  check_member("plant", o.plant, {"real", "matched"});
  check_member("controller", o.controller, {"closed-form", "dual"});
  check_positive("rtol", o.relative_tolerance);
  check_positive("atol", o.absolute_tolerance);
  check_positive("output-step", o.output_step_s);
  check_integer("max-steps", o.max_steps, 1, LONG_MAX);
  check_integer("max-rows", o.max_rows, 1, kMaxRowsLimit);
  check_non_negative("sample-rate", o.sample_rate_hz);
  check_non_negative("noise-scale", o.noise_scale);
  check_integer("delay-samples", o.delay_samples, 0, kMaxDelaySamples);
  check_member("design", o.design, {"thesis", "robust"});
  if (o.spool_limit_m) check_positive("spool-limit", *o.spool_limit_m);

  // Then how they combine.
  EhssScenario scenario = EhssScenario::defaults(o.reference_case == "step" ? EhssCase::step : EhssCase::sine);
  if (o.duration_s) scenario.simulation.duration_s = *o.duration_s;
  if (o.output_step_s > scenario.simulation.duration_s)
    throw EhssOptionError("output-step", "must not exceed the duration (" + text_of(scenario.simulation.duration_s) + " s)");
  std::copy(o.gains.begin(), o.gains.end(), scenario.c.begin());
  scenario.gamma = o.gamma;
  check_gamma_range(scenario);
  scenario.simulation.output_step_s = o.output_step_s;
  // Rows = intervals + 1, computed in double: the count itself may not fit an integer.
  const double rows = scenario.simulation.interval_count() + 1.0;
  if (!(rows <= static_cast<double>(o.max_rows))) {
    char text[300];
    std::snprintf(text, sizeof text,
                  "duration %g s at output step %g s would give %.4g rows, more than the limit of %lld; "
                  "lengthen the output step, shorten the duration or raise max-rows",
                  scenario.simulation.duration_s, o.output_step_s, rows, o.max_rows);
    throw EhssOptionError("max-rows", text);
  }
  const bool sampled = o.sample_rate_hz > 0.0;
  if (!sampled && o.noise)
    throw EhssOptionError("noise", "needs a sample rate (the continuous controller reads the exact state)");
  if (!sampled && o.delay_samples > 0) throw EhssOptionError("delay-samples", "needs a sample rate");
  if (o.modes && sampled) throw EhssOptionError("modes", "linearizes the continuous loop: drop the sample rate");
  if (sampled && 1.0 / o.sample_rate_hz > scenario.simulation.duration_s)
    throw EhssOptionError("sample-rate", "the sample period must not exceed the duration");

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
  scenario.design = o.design == "robust" ? EhssDesign::robust : EhssDesign::thesis;
  if (o.modes) scenario.modes_interval_s = kModesInterval_s;
  return scenario;
}

}  // namespace backstep::sim
