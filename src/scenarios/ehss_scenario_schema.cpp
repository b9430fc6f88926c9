// The one list of an EhssScenario's fields (ehss_scenario_schema.hpp), and how each kind of
// value is read from a flag's text, written, and checked against its rule.
#include "backstep/scenarios/ehss_scenario_schema.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <type_traits>
#include <utility>

namespace backstep::scenarios {
namespace {

std::string shortest(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char text[32];
  return std::string(text, std::to_chars(text, text + sizeof text, value).ptr);
}

// TOML needs a '.' or an exponent in a float.
std::string toml_real(double value) {
  std::string text = shortest(value);
  if (std::isfinite(value) && text.find_first_of(".e") == std::string::npos) text += ".0";
  return text;
}

bool decimal_integer(const std::string& text) {
  std::size_t i = !text.empty() && (text[0] == '-' || text[0] == '+') ? 1 : 0;
  if (i == text.size()) return false;
  for (; i < text.size(); ++i)
    if (!std::isdigit(static_cast<unsigned char>(text[i]))) return false;
  return true;
}

bool is_decimal_real(const std::string& text) {
  std::size_t i = !text.empty() && (text[0] == '-' || text[0] == '+') ? 1 : 0;
  const auto digits = [&] {
    const std::size_t start = i;
    while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) ++i;
    return i - start;
  };
  std::size_t mantissa = digits();
  if (i < text.size() && text[i] == '.') {
    ++i;
    mantissa += digits();
  }
  if (mantissa == 0) return false;
  if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    if (i < text.size() && (text[i] == '-' || text[i] == '+')) ++i;
    if (digits() == 0) return false;
  }
  return i == text.size();
}

std::string join(const std::vector<std::string>& words, const char* separator) {
  std::string text;
  for (const std::string& word : words) text += (text.empty() ? "" : separator) + word;
  return text;
}

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> items;
  std::size_t begin = 0;
  while (true) {
    const std::size_t end = text.find(separator, begin);
    items.push_back(text.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    if (end == std::string::npos) return items;
    begin = end + 1;
  }
}

std::string integer_range(long long lo, long long hi) {
  if (lo == 1 && hi == LLONG_MAX) return "a positive integer";
  return "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
}

const char* rule_text(EhssRealRule rule) {
  switch (rule) {
    case EhssRealRule::positive: return "must be positive and finite";
    case EhssRealRule::non_negative: return "must be >= 0 and finite";
    case EhssRealRule::at_least_one: return "must be >= 1 and finite";
    case EhssRealRule::fraction: return "must be from 0 to below 1";
    case EhssRealRule::any: break;
  }
  return "must be a finite number";
}

bool obeys(EhssRealRule rule, double v) {
  if (!std::isfinite(v)) return false;
  switch (rule) {
    case EhssRealRule::positive: return v > 0.0;
    case EhssRealRule::non_negative: return v >= 0.0;
    case EhssRealRule::at_least_one: return v >= 1.0;
    case EhssRealRule::fraction: return v >= 0.0 && v < 1.0;
    case EhssRealRule::any: break;
  }
  return true;
}

std::string selection_names(const EhssSelectionValue& s) {
  std::vector<std::string> names(s.names->begin(), s.names->end());
  return join(names, ",");
}

std::array<bool, 5> parse_selection(const EhssSelectionValue& s, const std::string& key, const std::string& text) {
  std::array<bool, 5> chosen{};
  if (text == "all") {
    chosen.fill(true);
    return chosen;
  }
  for (const std::string& name : split(text, ',')) {
    const auto found = std::find_if(s.names->begin(), s.names->end(), [&](const char* n) { return name == n; });
    if (found == s.names->end())
      throw EhssFieldError(key, "expected 'all' or names from " + selection_names(s) +
                                    " separated by commas, got '" + name + "' in '" + text + "'");
    const auto index = static_cast<std::size_t>(found - s.names->begin());
    if (chosen[index]) throw EhssFieldError(key, "'" + name + "' is named twice in '" + text + "'");
    chosen[index] = true;
  }
  return chosen;
}

// ---- the fields -------------------------------------------------------------------------------

template <class Enum>
EhssChoiceValue choice(Enum& member, std::vector<std::string> words) {
  return EhssChoiceValue{std::move(words), [&member] { return static_cast<int>(member); },
                         [&member](int index) { member = static_cast<Enum>(index); }};
}

template <class Int>
EhssIntegerValue integer(Int& member, long long lo, long long hi) {
  return EhssIntegerValue{[&member] { return static_cast<long long>(member); },
                          [&member](long long v) { member = static_cast<Int>(v); }, lo, hi,
                          std::is_unsigned_v<Int>};
}

EhssRealValue real(double& member, EhssRealRule rule = EhssRealRule::any) {
  return EhssRealValue{&member, 1, false, rule};
}

template <std::size_t N>
EhssRealValue reals(std::array<double, N>& values, EhssRealRule rule) {
  return EhssRealValue{values.data(), N, true, rule};
}

class FieldList {
 public:
  void add(std::string key, std::string flag, std::string help, EhssFieldValue value) {
    fields_.push_back(EhssField{std::move(key), std::move(flag), std::move(help), std::move(value)});
  }
  void add(std::string key, std::string help, EhssFieldValue value) {
    add(std::move(key), "", std::move(help), std::move(value));
  }
  std::vector<EhssField> take() { return std::move(fields_); }

 private:
  std::vector<EhssField> fields_;
};

// The physical parameters' own rules (PhysicalParameters::first_invalid) judge their values.
void add_physical_parameters(FieldList& f, const std::string& section, ehss::PhysicalParameters& p) {
  auto add = [&](const char* name, double& member, const char* help) { f.add(section + "." + name, help, real(member)); };
  add("ram_area_m2", p.ram_area_m2, "S, ram area (m^2)");
  add("total_volume_m3", p.total_volume_m3, "V_t, cylinder and hoses (m^3)");
  add("bulk_modulus_pa", p.bulk_modulus_pa, "beta_e, oil bulk modulus (Pa)");
  add("leakage_m3_per_s_pa", p.leakage_m3_per_s_pa, "C_tm, total leakage (m^3/s per Pa; >= 0)");
  add("flow_gain_m2_per_s_sqrt_pa", p.flow_gain_m2_per_s_sqrt_pa,
      "C = C_d w / sqrt(rho), valve flow gain (m^2/s per sqrt(Pa), x_v in m)");
  add("supply_pressure_pa", p.supply_pressure_pa, "P_s, supply pressure (Pa)");
  add("mass_kg", p.mass_kg, "m, actuator and load (kg)");
  add("valve_frequency_rad_s", p.valve_frequency_rad_s, "omega_e, valve natural frequency (rad/s)");
  add("valve_damping", p.valve_damping, "xi_e, valve damping ratio");
  add("friction_position_n_per_m2", p.friction_position_n_per_m2,
      "xi_1 of f_f = xi_1 x_L^2 + xi_2 v_L^2 (N/m^2; >= 0)");
  add("friction_velocity_n_s2_per_m2", p.friction_velocity_n_s2_per_m2, "xi_2 (N s^2/m^2; >= 0)");
}

void add_reference_and_plant(FieldList& f, EhssScenario& s) {
  f.add("reference.case", "case", "the reference: step (0.1 m through a 6th-order prefilter, 52.3 rad/s) or sine (0.1 sin(t) m)",
        choice(s.reference_case, {"step", "sine"}));
  f.add("plant.kind", "plant", "real: the thesis plant (sgn(x_v) orifice); matched: exactly the controller's model class",
        choice(s.plant, {"real", "matched"}));
  add_physical_parameters(f, "plant", s.plant_parameters);
  f.add("plant.spool_stroke_limit_m", "spool stroke limit of the real plant (m; 0 = none)",
        real(s.spool_stroke_limit_m, EhssRealRule::non_negative));
  f.add("plant.viscous_friction_n_s_per_m", "extra viscous friction B v_L of the real plant (N s/m; 0 = none)",
        real(s.viscous_friction_n_s_per_m, EhssRealRule::non_negative));
  f.add("plant.coulomb_friction_n", "extra Coulomb friction of the real plant (N; 0 = none)",
        real(s.coulomb_friction_n, EhssRealRule::non_negative));
  add_physical_parameters(f, "controller_nominal", s.controller_nominal);
}

void add_controller(FieldList& f, EhssScenario& s) {
  f.add("controller.kind", "tuning-functions: the adaptive backstepping law; pid: the PID baseline",
        choice(s.controller_kind, {"tuning-functions", "pid"}));
  f.add("controller.implementation", "controller",
        "closed-form (generated code, fast) or dual (the generic dual-number core): the same law",
        choice(s.controller_path, {"closed-form", "dual"}));
  f.add("controller.design", "design",
        "thesis: the thesis' normalized adaptation Gamma = gamma diag(Theta_nom^2) (works only as an ODE); "
        "robust: the [controller.robust] rates, projection, nonlinear damping, a Kalman filter when sampled; "
        "modular (sampled runs): the [controller.modular] least-squares identifier beside a law that treats "
        "the estimates as inputs",
        choice(s.design, {"thesis", "robust", "modular"}));
  f.add("controller.c", "gains", "gains c1..c5 (1/s)", reals(s.c, EhssRealRule::positive));
  f.add("controller.gamma", "gamma",
        "adaptation rate scale: Gamma = gamma diag(Theta_nom^2), gamma_k = gamma rho_k,nom^2; 0 = no adaptation",
        real(s.gamma));
  f.add("controller.estimates", "estimates",
        "the modular design's parameters: identified (its identifier) or true (the oracle baseline: the law "
        "reads the rig's true parameters, nothing adapts)",
        choice(s.estimates, {"identified", "true"}));
  f.add("controller.spool_command_limit_m", "spool-limit", "saturation of the spool command, +-M (m; 0 = none)",
        real(s.spool_command_limit_m, EhssRealRule::non_negative));
}

void add_tunings(FieldList& f, EhssScenario& s) {
  using R = EhssRealRule;
  EhssRobustTuning& r = s.robust;
  f.add("controller.robust.theta_rate", "Gamma_jj = gamma rate_j Theta_nom,j^2 (theta1..theta6, b2, b3)",
        reals(r.theta_rate, R::positive));
  f.add("controller.robust.rho_rate", "gamma_k = gamma rate_k rho_k,nom^2 (rho2, rho3, rho5)",
        reals(r.rho_rate, R::positive));
  f.add("controller.robust.kappa_w",
        "damping kappa_w,i z_i w_i' Gamma w_i: the parameter error (docs/projection-and-damping.md)",
        reals(r.kappa_w, R::non_negative));
  f.add("controller.robust.kappa_theta", "damping kappa_theta,i A_i Gamma A_i': errors in the applied estimate rates",
        reals(r.kappa_theta, R::non_negative));
  f.add("controller.robust.kappa_x", "damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2: unmodelled terms",
        reals(r.kappa_x, R::non_negative));
  f.add("controller.robust.box", "every estimate stays within [1/box, box] x its nominal value (>= 1)",
        real(r.box, R::at_least_one));
  f.add("controller.robust.process_noise", "Kalman filter model-error intensity per state (per-unit^2 per s)",
        reals(r.process_noise, R::non_negative));

  EhssModularTuning& m = s.modular;
  f.add("controller.modular.kappa_x", "damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2 of the law",
        reals(m.kappa_x, R::non_negative));
  f.add("controller.modular.filter_rate_rad_s", "lambda of the identifier's filters lambda/(s + lambda) (rad/s)",
        real(m.filter_rate_rad_s, R::positive));
  f.add("controller.modular.prior_sd", "prior standard deviation, fraction of each nominal parameter (x gamma)",
        real(m.prior_sd, R::non_negative));
  f.add("controller.modular.drift_per_s", "random-walk intensity, (fraction of nominal)^2 per s (x gamma^2)",
        real(m.drift_per_s, R::non_negative));
  f.add("controller.modular.equation_sd_factor", "equation error = factor x lambda x the sensor's sigma",
        real(m.equation_sd_factor, R::positive));
  f.add("controller.modular.box", "every estimate stays within [1/box, box] x its nominal value (>= 1)",
        real(m.box, R::at_least_one));
  f.add("controller.modular.saturation_margin",
        "a sample with the spool within this fraction of its stroke limit, or the command at its limit, is not "
        "used for identification (0 to below 1)",
        real(m.saturation_margin, R::fraction));
  f.add("controller.modular.state_filter",
        "the law reads the [controller.robust] Kalman filter's state (the identifier: the measurements)",
        EhssBooleanValue{&m.state_filter});

  PidGains& pid = s.pid;
  f.add("controller.pid.kp_m_per_m", "PID proportional gain (m of spool per m)", real(pid.kp_m_per_m, R::non_negative));
  f.add("controller.pid.ki_m_per_m_s", "PID integral gain (m of spool per m s)", real(pid.ki_m_per_m_s, R::non_negative));
  f.add("controller.pid.kd_m_s_per_m", "PID derivative gain (m s of spool per m)", real(pid.kd_m_s_per_m, R::non_negative));
  f.add("controller.pid.spool_limit_m", "PID command limit (m)", real(pid.spool_limit_m, R::positive));
}

void add_sampling(FieldList& f, EhssScenario& s) {
  using R = EhssRealRule;
  EhssSampling& p = s.sampling;
  f.add("sampling.sample_rate_hz", "sample-rate",
        "the controller sampled at this rate (Hz), zero-order hold, estimates updated at the samples; "
        "0 = continuous (the controller inside the ODE)",
        real(p.sample_rate_hz, R::non_negative));
  f.add("sampling.delay_samples", "delay-samples",
        "computation delay of a sampled run: u computed at t_k is applied from t_{k+D} (samples)",
        integer(p.delay_samples, 0, kMaxDelaySamples));
  f.add("sampling.noise", "noise",
        "sensor noise of a sampled run (sigma: x_L 1 um, v_L 1 mm/s, P_L 0.1 % of P_s, x_v 1 um, v_v 1 mm/s)",
        EhssBooleanValue{&p.noise});
  f.add("sampling.noise_scale", "noise-scale", "factor on the noise's sigma", real(p.noise_scale, R::non_negative));
  f.add("sampling.noise_channel_scale", "factor on each sensor's sigma (x_L, v_L, P_L, x_v, v_v); 0 = that sensor exact",
        reals(p.noise_channel_scale, R::non_negative));
  f.add("sampling.seed", "seed", "seed of the sensor noise (0 .. 2^63-1)",
        integer(p.seed, 0, static_cast<long long>(kMaxSeed)));
  f.add("sampling.sensors", "sensors",
        "the states a sampled controller reads (of x_L, v_L, P_L, x_v, v_v, or all); the Kalman filter "
        "estimates the rest",
        EhssSelectionValue{&ehss_sensor_names(), &p.sensors});
  f.add("sampling.position_resolution_m", "position-resolution",
        "resolution of the position sensor, an encoder's count (m; 0 = none)",
        real(p.position_resolution_m, R::non_negative));
  f.add("sampling.pressure_resolution_pa", "pressure-resolution",
        "resolution of the load pressure sensor, its ADC's count (Pa; 0 = none)",
        real(p.pressure_resolution_pa, R::non_negative));
  f.add("sampling.integrator", "integrator",
        "what integrates the rig between samples: arkode (ARKODE's one-step explicit Runge-Kutta method) or "
        "cvode (CVODE's BDF, restarted at every sample); tolerances: simulation.cvode",
        choice(p.integrator, {"arkode", "cvode"}));
}

void add_simulation(FieldList& f, EhssScenario& s) {
  using R = EhssRealRule;
  sim::SimulationOptions& o = s.simulation;
  f.add("simulation.duration_s", "duration", "simulated time (s)", real(o.duration_s, R::positive));
  f.add("simulation.output_step_s", "output-step", "output grid step (s)", real(o.output_step_s, R::positive));
  sim::CvodeOptions& c = o.cvode;
  f.add("simulation.cvode.relative_tolerance", "rtol", "relative tolerance of the integrators",
        real(c.relative_tolerance, R::positive));
  f.add("simulation.cvode.absolute_tolerance", "atol", "absolute tolerance of the integrators (per-unit states)",
        real(c.absolute_tolerance, R::positive));
  f.add("simulation.cvode.max_steps_per_output", "max-steps", "integrator step limit between two output times",
        integer(c.max_steps_per_output, 1, LONG_MAX));
  f.add("simulation.cvode.max_step_size", "largest step (s; 0 = no limit)", real(c.max_step_size, R::non_negative));
  f.add("simulation.cvode.initial_step_size", "first step (s; 0 = CVODE's estimate)",
        real(c.initial_step_size, R::non_negative));
  f.add("simulation.cvode.max_order", "BDF order, 1..5", integer(c.max_order, 1, 5));
  f.add("simulation.cvode.use_exact_jacobian", "false: difference-quotient Jacobian",
        EhssBooleanValue{&c.use_exact_jacobian});
}

template <class Pick>
const EhssField* find_by(const std::vector<EhssField>& fields, Pick pick) {
  const auto found = std::find_if(fields.begin(), fields.end(), pick);
  return found == fields.end() ? nullptr : &*found;
}

}  // namespace

std::variant<double, std::string> parse_ehss_real(const std::string& text) {
  if (text.empty()) return std::string("is empty, expected a number");
  if (!is_decimal_real(text)) return "'" + text + "' is not a number";
  errno = 0;
  const double value = std::strtod(text.c_str(), nullptr);
  // strtod's ERANGE: an overflow to ±inf or an underflow to 0 or a subnormal, which would
  // silently change meaning (a γ of 1e-400 would be 0: no adaptation).
  if (errno == ERANGE) return "is out of range, got " + text + " (beyond what a double holds)";
  return value;
}

bool is_ehss_decimal_integer(const std::string& text) { return decimal_integer(text); }

std::string EhssField::keyword() const {
  std::string name = flag;
  std::replace(name.begin(), name.end(), '-', '_');
  return name;
}

std::string EhssField::text() const {
  struct Text {
    std::string operator()(const EhssRealValue& r) const {
      std::vector<std::string> items;
      for (std::size_t i = 0; i < r.size; ++i) items.push_back(shortest(r.data[i]));
      return join(items, ",");
    }
    std::string operator()(const EhssIntegerValue& i) const { return std::to_string(i.get()); }
    std::string operator()(const EhssBooleanValue& b) const { return *b.value ? "on" : "off"; }
    std::string operator()(const EhssChoiceValue& c) const { return c.words.at(static_cast<std::size_t>(c.get())); }
    std::string operator()(const EhssSelectionValue& s) const {
      if (std::all_of(s.chosen->begin(), s.chosen->end(), [](bool b) { return b; })) return "all";
      std::vector<std::string> names;
      for (std::size_t i = 0; i < s.names->size(); ++i)
        if ((*s.chosen)[i]) names.emplace_back((*s.names)[i]);
      return join(names, ",");
    }
  };
  return std::visit(Text{}, value);
}

std::string EhssField::toml() const {
  struct Toml {
    std::string operator()(const EhssRealValue& r) const {
      if (!r.is_array) return toml_real(*r.data);
      std::vector<std::string> items;
      for (std::size_t i = 0; i < r.size; ++i) items.push_back(toml_real(r.data[i]));
      return "[" + join(items, ", ") + "]";
    }
    std::string operator()(const EhssIntegerValue& i) const { return std::to_string(i.get()); }
    std::string operator()(const EhssBooleanValue& b) const { return *b.value ? "true" : "false"; }
    std::string operator()(const EhssChoiceValue& c) const {
      return "\"" + c.words.at(static_cast<std::size_t>(c.get())) + "\"";
    }
    std::string operator()(const EhssSelectionValue& s) const {
      std::vector<std::string> names;
      for (std::size_t i = 0; i < s.names->size(); ++i)
        if ((*s.chosen)[i]) names.push_back("\"" + std::string((*s.names)[i]) + "\"");
      return "[" + join(names, ", ") + "]";
    }
  };
  return std::visit(Toml{}, value);
}

void EhssField::set_text(const std::string& text) const {
  struct Set {
    const std::string& key;
    const std::string& text;
    void operator()(const EhssRealValue& r) const {
      const std::vector<std::string> items = r.is_array ? split(text, ',') : std::vector<std::string>{text};
      if (items.size() != r.size)
        throw EhssFieldError(key, "expected exactly " + std::to_string(r.size) + " comma-separated numbers, got '" +
                                      text + "'");
      std::vector<double> values;
      for (const std::string& item : items) {
        const auto parsed = parse_ehss_real(item);
        if (const auto* why = std::get_if<std::string>(&parsed)) throw EhssFieldError(key, *why);
        values.push_back(std::get<double>(parsed));
      }
      std::copy(values.begin(), values.end(), r.data);
    }
    void operator()(const EhssIntegerValue& i) const {
      const std::string range = integer_range(i.lo, i.hi);
      if (!decimal_integer(text)) throw EhssFieldError(key, "must be " + range + ", got '" + text + "'");
      errno = 0;
      const long long v = std::strtoll(text.c_str(), nullptr, 10);
      if (errno == ERANGE || v < i.lo || v > i.hi) throw EhssFieldError(key, "must be " + range + ", got " + text);
      i.set(v);
    }
    void operator()(const EhssBooleanValue& b) const {
      if (text != "on" && text != "off") throw EhssFieldError(key, "must be one of off, on, got '" + text + "'");
      *b.value = text == "on";
    }
    void operator()(const EhssChoiceValue& c) const {
      const auto found = std::find(c.words.begin(), c.words.end(), text);
      if (found == c.words.end())
        throw EhssFieldError(key, "must be one of " + join(c.words, ", ") + ", got '" + text + "'");
      c.set(static_cast<int>(found - c.words.begin()));
    }
    void operator()(const EhssSelectionValue& s) const { *s.chosen = parse_selection(s, key, text); }
  };
  std::visit(Set{key, text}, value);
}

std::optional<std::string> EhssField::rule_problem() const {
  if (const auto* r = std::get_if<EhssRealValue>(&value)) {
    for (std::size_t i = 0; i < r->size; ++i)
      if (!obeys(r->rule, r->data[i]))
        return (r->is_array ? "entry " + std::to_string(i + 1) + " " : std::string()) + rule_text(r->rule) +
               ", got " + shortest(r->data[i]);
  } else if (const auto* i = std::get_if<EhssIntegerValue>(&value)) {
    const long long v = i->get();
    if (i->is_unsigned && v < 0)  // beyond LLONG_MAX, so beyond every hi
      return "must be " + integer_range(i->lo, i->hi) + ", got " + std::to_string(static_cast<unsigned long long>(v));
    if (v < i->lo || v > i->hi) return "must be " + integer_range(i->lo, i->hi) + ", got " + std::to_string(v);
  } else if (const auto* c = std::get_if<EhssChoiceValue>(&value)) {
    const int index = c->get();
    if (index < 0 || index >= static_cast<int>(c->words.size()))
      return "must be one of " + join(c->words, ", ") + ", got the value " + std::to_string(index);
  }
  return std::nullopt;
}

std::string EhssField::kind() const {
  struct Kind {
    std::string operator()(const EhssRealValue& r) const {
      const char* rule = r.rule == EhssRealRule::positive       ? " > 0"
                         : r.rule == EhssRealRule::non_negative ? " >= 0"
                         : r.rule == EhssRealRule::at_least_one ? " >= 1"
                         : r.rule == EhssRealRule::fraction     ? " in [0,1)"
                                                                : "";
      return r.is_array ? std::to_string(r.size) + " NUMBERS" + rule + ", comma-separated" : "NUMBER" + std::string(rule);
    }
    std::string operator()(const EhssIntegerValue& i) const {
      return i.lo == 1 && i.hi == LLONG_MAX ? "INTEGER > 0"
                                            : "INTEGER in [" + std::to_string(i.lo) + "," + std::to_string(i.hi) + "]";
    }
    std::string operator()(const EhssBooleanValue&) const { return "off|on"; }
    std::string operator()(const EhssChoiceValue& c) const { return join(c.words, "|"); }
    std::string operator()(const EhssSelectionValue& s) const { return "all|NAMES from " + selection_names(s); }
  };
  return std::visit(Kind{}, value);
}

std::vector<EhssField> ehss_scenario_fields(EhssScenario& scenario) {
  FieldList fields;
  add_reference_and_plant(fields, scenario);
  add_controller(fields, scenario);
  add_tunings(fields, scenario);
  add_sampling(fields, scenario);
  add_simulation(fields, scenario);
  return fields.take();
}

const EhssField* find_ehss_field(const std::vector<EhssField>& fields, std::string_view key) {
  return find_by(fields, [&](const EhssField& f) { return f.key == key; });
}

const EhssField* find_ehss_field_by_flag(const std::vector<EhssField>& fields, std::string_view flag) {
  return flag.empty() ? nullptr : find_by(fields, [&](const EhssField& f) { return f.flag == flag; });
}

const EhssField* find_ehss_field_by_keyword(const std::vector<EhssField>& fields, std::string_view keyword) {
  return keyword.empty() ? nullptr : find_by(fields, [&](const EhssField& f) { return f.keyword() == keyword; });
}

const char* ehss_flag_of_field(std::string_view key) {
  // Not a field: an output request, set with the file --modes names.
  if (key == "modes_interval_s") return "modes";
  // The keys and flags of the defaults' fields, which every scenario shares.
  static const std::vector<std::pair<std::string, std::string>> flags = [] {
    static EhssScenario defaults = EhssScenario::defaults(EhssCase::step);
    std::vector<std::pair<std::string, std::string>> pairs;
    for (const EhssField& f : ehss_scenario_fields(defaults))
      if (!f.flag.empty()) pairs.emplace_back(f.key, f.flag);
    return pairs;
  }();
  for (const auto& [field_key, flag] : flags)
    if (field_key == key) return flag.c_str();
  return nullptr;
}

}  // namespace backstep::scenarios
