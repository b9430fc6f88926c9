#include "ehss_fmu.hpp"

#include <climits>
#include <stdexcept>
#include <variant>

namespace backstep::fmi {

using scenarios::EhssField;

namespace {

bool is_master_setting(const std::string& key) {
  return key == "simulation.duration_s" || key == "simulation.output_step_s";
}

// Runs `set`, and undoes it (with `restore`) when the field's own rule then refuses the value.
template <class Set, class Restore>
void set_checked(const EhssField& field, Set&& set, Restore&& restore) {
  set();
  if (const auto why = field.rule_problem()) {
    restore();
    throw std::invalid_argument(*why);
  }
}

}  // namespace

EhssScenarioSlave::EhssScenarioSlave()
    : scenario_(scenarios::EhssScenario::defaults(scenarios::EhssCase::step)) {
  scenario_.sampling.sample_rate_hz = kDefaultSampleRateHz;
  fields_ = scenarios::ehss_scenario_fields(scenario_);
  for (const EhssField& field : fields_)
    if (!is_master_setting(field.key)) add_field(field);
}

void EhssScenarioSlave::add_field(const EhssField& field) {
  const EhssField* f = &field;  // fields_ is not resized after construction
  auto text_variable = [&](const std::string& description) {
    Variable v;
    v.name = f->key;
    v.description = description;
    v.type = VariableType::string;
    v.get_string = [f] { return f->text(); };
    v.set_string = [f](const std::string& text) {
      const std::string before = f->text();
      set_checked(*f, [&] { f->set_text(text); }, [&] { f->set_text(before); });
    };
    variables_.push_back(std::move(v));
  };
  if (const auto* real = std::get_if<scenarios::EhssRealValue>(&f->value)) {
    for (std::size_t i = 0; i < real->size; ++i) {
      double* data = real->data + i;
      add_real(real->is_array ? f->key + "[" + std::to_string(i + 1) + "]" : f->key, f->help, Causality::parameter,
               [data] { return *data; },
               [f, data](double x) {
                 const double before = *data;
                 set_checked(*f, [&] { *data = x; }, [&] { *data = before; });
               });
    }
  } else if (const auto* integer = std::get_if<scenarios::EhssIntegerValue>(&f->value)) {
    if (integer->lo < INT_MIN || integer->hi > INT_MAX || integer->is_unsigned) {
      text_variable(f->help + " (a decimal integer, " + f->kind() + ")");  // beyond fmi2Integer's 32 bits
      return;
    }
    Variable v;
    v.name = f->key;
    v.description = f->help;
    v.type = VariableType::integer;
    v.integer_min = static_cast<int>(integer->lo);
    v.integer_max = static_cast<int>(integer->hi);
    v.get_integer = [integer] { return static_cast<int>(integer->get()); };
    v.set_integer = [f, integer](int x) {
      const long long before = integer->get();
      set_checked(*f, [&] { integer->set(x); }, [&] { integer->set(before); });
    };
    variables_.push_back(std::move(v));
  } else if (const auto* boolean = std::get_if<scenarios::EhssBooleanValue>(&f->value)) {
    Variable v;
    v.name = f->key;
    v.description = f->help;
    v.type = VariableType::boolean;
    bool* value = boolean->value;
    v.get_boolean = [value] { return *value; };
    v.set_boolean = [value](bool x) { *value = x; };
    variables_.push_back(std::move(v));
  } else {
    text_variable(f->help + " (" + f->kind() + ")");
  }
}

void EhssScenarioSlave::check_step(double t, double h, double expected_t) const {
  check_sampled_step(t, h, expected_t, sample_period_s(), "1/sampling.sample_rate_hz");
}

}  // namespace backstep::fmi
