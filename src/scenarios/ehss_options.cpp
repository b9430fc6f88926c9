#include "backstep/scenarios/ehss_options.hpp"

#include <cfloat>
#include <cmath>
#include <string>

#include "backstep/argument_checks.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"

namespace backstep::scenarios {
namespace {

const char* kind_of(const EhssFieldInput& input) {
  static const char* const kinds[] = {"true or false", "an integer", "a number", "a text", "numbers", "names"};
  return kinds[input.index()];
}

// A number as a decimal text could give it without strtod's ERANGE: no subnormal.
double checked(const std::string& flag, double value) {
  if (value != 0.0 && std::abs(value) < DBL_MIN)
    throw EhssOptionError(flag, "is out of range, got " + checks::text_of(value) + " (beyond what a double holds)");
  return value;
}

// Sets `field` from a front end's typed value; a text is read as the field's flag reads it.
void apply(const EhssField& field, const EhssFieldInput& input) {
  const std::string& flag = field.flag;
  const auto refuse = [&](const std::string& expected) {
    throw EhssOptionError(flag, "expected " + expected + ", got " + kind_of(input));
  };
  if (const auto* text = std::get_if<std::string>(&input)) {
    if (std::holds_alternative<EhssRealValue>(field.value) && !std::get<EhssRealValue>(field.value).is_array)
      refuse("a number");
    try {
      field.set_text(*text);
    } catch (const EhssFieldError& e) {
      throw EhssOptionError(flag, e.what());
    }
  } else if (const auto* real = std::get_if<EhssRealValue>(&field.value)) {
    if (real->is_array) {
      const auto* values = std::get_if<std::vector<double>>(&input);
      if (values == nullptr) refuse(std::to_string(real->size) + " numbers");
      if (values->size() != real->size)
        throw EhssOptionError(flag, "expected exactly " + std::to_string(real->size) + " numbers, got " +
                                        std::to_string(values->size()));
      for (std::size_t i = 0; i < real->size; ++i) real->data[i] = checked(flag, (*values)[i]);
    } else if (const auto* d = std::get_if<double>(&input)) {
      *real->data = checked(flag, *d);
    } else if (const auto* i = std::get_if<long long>(&input)) {
      *real->data = static_cast<double>(*i);
    } else {
      refuse("a number");
    }
  } else if (const auto* integer = std::get_if<EhssIntegerValue>(&field.value)) {
    const auto* v = std::get_if<long long>(&input);
    if (v == nullptr) refuse("an integer");
    if (const auto why = ehss_integer_range_problem(*v, integer->lo, integer->hi)) throw EhssOptionError(flag, *why);
    integer->set(*v);
  } else if (const auto* boolean = std::get_if<EhssBooleanValue>(&field.value)) {
    const auto* v = std::get_if<bool>(&input);
    if (v == nullptr) refuse("true, false, 'on' or 'off'");
    *boolean->value = *v;
  } else if (std::holds_alternative<EhssSelectionValue>(field.value)) {
    const auto* names = std::get_if<std::vector<std::string>>(&input);
    if (names == nullptr) refuse("names or a comma-separated text");
    std::string text;
    for (const std::string& name : *names) text += (text.empty() ? "" : ",") + name;
    try {
      field.set_text(text);
    } catch (const EhssFieldError& e) {
      throw EhssOptionError(flag, e.what());
    }
  } else {
    refuse("a text");
  }
  if (const auto why = field.rule_problem()) throw EhssOptionError(flag, *why);
}

}  // namespace

EhssScenario ehss_scenario_from_options(const EhssRunOptions& o) {
  // The defaults are the reference case's: it is applied first, like a command line's --case.
  EhssScenario scenario = EhssScenario::defaults(EhssCase::step);
  for (const auto& [keyword, input] : o.fields)
    if (keyword == "case") apply(*find_ehss_field(ehss_scenario_fields(scenario), "reference.case"), input);
  scenario = EhssScenario::defaults(scenario.reference_case);
  const std::vector<EhssField> fields = ehss_scenario_fields(scenario);
  for (const auto& [keyword, input] : o.fields) {
    const EhssField* field = find_ehss_field_by_keyword(fields, keyword);
    if (field == nullptr) throw EhssOptionError(keyword, "is not an option of a run");
    apply(*field, input);
  }
  if (const auto why = ehss_integer_range_problem(o.max_rows, 1, kMaxRowsLimit)) throw EhssOptionError("max-rows", *why);
  if (const auto why = ehss_integer_range_problem(o.max_samples, 1, kMaxSamplesLimit))
    throw EhssOptionError("max-samples", *why);
  if (o.modes) scenario.modes_interval_s = kModesInterval_s;

  // Then how they combine, by the rules ehss_sim applies in the same order.
  if (const auto rows = find_row_limit_problem(scenario, o.max_rows)) throw EhssOptionError("max-rows", *rows);
  if (const auto samples = find_sample_limit_problem(scenario, o.max_samples))
    throw EhssOptionError("max-samples", *samples);
  if (const auto problem = find_ehss_scenario_problem(scenario)) {
    const char* flag = ehss_flag_of_field(problem->field);
    throw EhssOptionError(flag != nullptr ? flag : problem->field, problem->message);
  }
  return scenario;
}

}  // namespace backstep::scenarios
