// Scenario files: one table of keys (name, comment, the scenario member it sets) drives the
// reader, the writer and the list of known keys, so the three cannot drift apart.
#include "backstep/scenarios/ehss_scenario_file.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <ostream>
#include <sstream>
#include <string_view>
#include <system_error>
#include <variant>
#include <vector>

#include <toml++/toml.h>

namespace backstep::sim {
namespace {

// Every key with its comment is about 5 KB; a file near this limit is not a scenario.
constexpr std::size_t kMaxScenarioFileBytes = 1 << 20;

// A key naming one of a few words, stored in an enum.
struct Choice {
  std::vector<std::string> words;
  std::function<int()> get;
  std::function<void(int)> set;
};

struct Reals {
  double* data;
  std::size_t size;
};

// A key naming a subset of a few words (an array of strings), stored as one flag per word.
struct Selection {
  const std::array<const char*, 5>* words;
  std::array<bool, 5>* chosen;
};

using Target = std::variant<double*, int*, long*, bool*, std::uint64_t*, Reals, Choice, Selection>;

struct Key {
  std::string name;     // dotted: "plant.mass_kg"
  std::string comment;  // written after the value
  Target target;
};

template <class Enum>
Choice choice(Enum& member, std::vector<std::string> words) {
  return Choice{std::move(words), [&member] { return static_cast<int>(member); },
                [&member](int index) { member = static_cast<Enum>(index); }};
}

template <std::size_t N>
Reals reals(std::array<double, N>& values) {
  return Reals{values.data(), N};
}

void add_physical_parameters(std::vector<Key>& keys, const std::string& section, ehss::PhysicalParameters& p) {
  auto add = [&](const char* name, double& member, const char* comment) {
    keys.push_back({section + "." + name, comment, &member});
  };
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
  add("friction_position_n_per_m2", p.friction_position_n_per_m2, "xi_1 of f_f = xi_1 x_L^2 + xi_2 v_L^2 (N/m^2; >= 0)");
  add("friction_velocity_n_s2_per_m2", p.friction_velocity_n_s2_per_m2, "xi_2 (N s^2/m^2; >= 0)");
}

// Every key of a scenario file, in the order written, pointing into `s`.
std::vector<Key> keys_of(EhssScenario& s) {
  std::vector<Key> keys;
  keys.push_back({"reference.case", "step: 0.1 m through a 6th-order prefilter (52.3 rad/s); sine: 0.1 sin(t) m",
                  choice(s.reference_case, {"step", "sine"})});

  keys.push_back({"plant.kind", "real: the thesis plant (sgn(x_v) orifice); matched: the controller's model class",
                  choice(s.plant, {"real", "matched"})});
  add_physical_parameters(keys, "plant", s.plant_parameters);
  keys.push_back({"plant.spool_stroke_limit_m", "spool stroke limit of the real plant (m; 0 = none)",
                  &s.spool_stroke_limit_m});
  keys.push_back({"plant.viscous_friction_n_s_per_m", "extra viscous friction B v_L of the real plant (N s/m)",
                  &s.viscous_friction_n_s_per_m});
  keys.push_back({"plant.coulomb_friction_n", "extra Coulomb friction of the real plant (N)", &s.coulomb_friction_n});

  add_physical_parameters(keys, "controller_nominal", s.controller_nominal);

  keys.push_back({"controller.kind", "tuning-functions: the adaptive backstepping law; pid: the PID baseline",
                  choice(s.controller_kind, {"tuning-functions", "pid"})});
  keys.push_back({"controller.implementation", "closed-form (generated) or dual (dual-number core): the same law",
                  choice(s.controller_path, {"closed-form", "dual"})});
  keys.push_back({"controller.design",
                  "thesis: Gamma = gamma diag(Theta_nom^2); robust: the [controller.robust] rates, "
                  "projection, damping, Kalman filter when sampled; modular: the [controller.modular] "
                  "identifier beside a non-adapting law (sampled runs only)",
                  choice(s.design, {"thesis", "robust", "modular"})});
  keys.push_back({"controller.c", "gains c1..c5 (1/s)", reals(s.c)});
  keys.push_back({"controller.gamma", "adaptation rate scale; 0 = no adaptation", &s.gamma});
  keys.push_back({"controller.estimates",
                  "identified: the modular design's identifier; true: the oracle, the law reads the rig's true "
                  "parameters and nothing adapts", choice(s.estimates, {"identified", "true"})});
  keys.push_back({"controller.spool_command_limit_m", "saturation of the spool command (m; 0 = none)",
                  &s.spool_command_limit_m});

  EhssRobustTuning& r = s.robust;
  keys.push_back({"controller.robust.theta_rate", "Gamma_jj = gamma rate_j Theta_nom,j^2 (theta1..theta6, b2, b3)",
                  reals(r.theta_rate)});
  keys.push_back({"controller.robust.rho_rate", "gamma_k = gamma rate_k rho_k,nom^2 (rho2, rho3, rho5)",
                  reals(r.rho_rate)});
  keys.push_back({"controller.robust.kappa_w", "damping kappa_w,i z_i w_i' Gamma w_i: the parameter error (docs/projection-and-damping.md)", reals(r.kappa_w)});
  keys.push_back({"controller.robust.kappa_theta", "damping kappa_theta,i A_i Gamma A_i': errors in the applied estimate rates",
                  reals(r.kappa_theta)});
  keys.push_back({"controller.robust.kappa_x", "damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2: unmodelled terms", reals(r.kappa_x)});
  keys.push_back({"controller.robust.box", "every estimate stays within [1/box, box] x its nominal value (>= 1)",
                  &r.box});
  keys.push_back({"controller.robust.process_noise",
                  "Kalman filter model-error intensity per state (per-unit^2 per s)", reals(r.process_noise)});

  EhssModularTuning& mod = s.modular;
  keys.push_back({"controller.modular.kappa_x", "damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2 of the law",
                  reals(mod.kappa_x)});
  keys.push_back({"controller.modular.filter_rate_rad_s", "lambda of the identifier's filters lambda/(s + lambda) (rad/s)",
                  &mod.filter_rate_rad_s});
  keys.push_back({"controller.modular.prior_sd", "prior standard deviation, fraction of each nominal parameter (x gamma)",
                  &mod.prior_sd});
  keys.push_back({"controller.modular.drift_per_s", "random-walk intensity, (fraction of nominal)^2 per s (x gamma^2)",
                  &mod.drift_per_s});
  keys.push_back({"controller.modular.equation_sd_factor", "equation error = factor x lambda x the sensor's sigma",
                  &mod.equation_sd_factor});
  keys.push_back({"controller.modular.box", "every estimate stays within [1/box, box] x its nominal value (>= 1)",
                  &mod.box});
  keys.push_back({"controller.modular.saturation_margin",
                  "a sample with the spool within this fraction of its stroke limit, or the command at its "
                  "limit, is not used for identification", &mod.saturation_margin});
  keys.push_back({"controller.modular.state_filter",
                  "the law reads the [controller.robust] Kalman filter's state (the identifier: the measurements)",
                  &mod.state_filter});

  keys.push_back({"controller.pid.kp_m_per_m", "PID proportional gain (m of spool per m)", &s.pid.kp_m_per_m});
  keys.push_back({"controller.pid.ki_m_per_m_s", "PID integral gain (m of spool per m s)", &s.pid.ki_m_per_m_s});
  keys.push_back({"controller.pid.kd_m_s_per_m", "PID derivative gain (m s of spool per m)", &s.pid.kd_m_s_per_m});
  keys.push_back({"controller.pid.spool_limit_m", "PID command limit (m)", &s.pid.spool_limit_m});

  keys.push_back({"sampling.sample_rate_hz", "controller sampled at this rate (Hz); 0 = continuous (an ODE)",
                  &s.sampling.sample_rate_hz});
  keys.push_back({"sampling.delay_samples", "u computed at t_k applied from t_{k+D}", &s.sampling.delay_samples});
  keys.push_back({"sampling.noise", "sensor noise (needs a sample rate): x_L 1 um, v_L 1 mm/s, P_L 0.1 % of P_s, "
                  "x_v 1 um, v_v 1 mm/s (sigma)", &s.sampling.noise});
  keys.push_back({"sampling.noise_scale", "factor on the noise's sigma", &s.sampling.noise_scale});
  keys.push_back({"sampling.noise_channel_scale",
                  "factor on each sensor's sigma (x_L, v_L, P_L, x_v, v_v); 0 = that sensor exact",
                  reals(s.sampling.noise_channel_scale)});
  keys.push_back({"sampling.seed", "seed of the noise (0 .. 2^63-1)", &s.sampling.seed});
  keys.push_back({"sampling.sensors",
                  "the states a sampled controller reads (of x_L, v_L, P_L, x_v, v_v); the Kalman filter "
                  "estimates the rest", Selection{&ehss_sensor_names(), &s.sampling.sensors}});
  keys.push_back({"sampling.position_resolution_m", "resolution of the position sensor (m; 0 = none)",
                  &s.sampling.position_resolution_m});
  keys.push_back({"sampling.integrator",
                  "arkode (one-step explicit Runge-Kutta) or cvode (BDF) between samples; tolerances: simulation.cvode",
                  choice(s.sampling.integrator, {"arkode", "cvode"})});

  SimulationOptions& o = s.simulation;
  keys.push_back({"simulation.duration_s", "simulated time (s)", &o.duration_s});
  keys.push_back({"simulation.output_step_s", "output grid step (s)", &o.output_step_s});
  keys.push_back({"simulation.cvode.relative_tolerance", "", &o.cvode.relative_tolerance});
  keys.push_back({"simulation.cvode.absolute_tolerance", "per-unit states", &o.cvode.absolute_tolerance});
  keys.push_back({"simulation.cvode.max_steps_per_output", "CVODE step limit between two output times",
                  &o.cvode.max_steps_per_output});
  keys.push_back({"simulation.cvode.max_step_size", "s; 0 = no limit", &o.cvode.max_step_size});
  keys.push_back({"simulation.cvode.initial_step_size", "s; 0 = CVODE's estimate", &o.cvode.initial_step_size});
  keys.push_back({"simulation.cvode.max_order", "BDF order, 1..5", &o.cvode.max_order});
  keys.push_back({"simulation.cvode.use_exact_jacobian",
                  "false: difference-quotient Jacobian",
                  &o.cvode.use_exact_jacobian});
  return keys;
}

// The comment above each table.
const char* section_comment(const std::string& section) {
  if (section == "reference") return "The reference the load position x_L tracks.";
  if (section == "plant") return "The simulated rig, SI units (thesis Table 4.2; docs/ehss-model.md).";
  if (section == "controller_nominal")
    return "What the controller believes: its model and initial estimates (the thesis' \"*\" set:\n"
           "# S* = 0.9 S, V_t* = 0.9 V_t, beta_e* = 1.1 beta_e, C_tm* = 0.8 C_tm, C* = 0.9 C, m* = 0.8 m, xi_e* = 1.1 xi_e).";
  if (section == "controller") return "The control law and its gains.";
  if (section == "controller.robust") return "The robust design's tuning (used when design = \"robust\").";
  if (section == "controller.modular")
    return "The modular design's tuning (used when design = \"modular\"): a least-squares identifier\n"
           "# at the sample rate beside a law that treats the estimates as inputs (docs/sampled-data.md).";
  if (section == "controller.pid") return "The PID baseline (used when kind = \"pid\").";
  if (section == "sampling") return "The controller as it runs on a DSP, or as an ODE.";
  if (section == "simulation") return "The run: simulated time and output grid.";
  if (section == "simulation.cvode") return "The integrators: CVODE (BDF) settings; between samples ARKODE uses the tolerances and step limits.";
  return "";
}

std::string section_of(const std::string& key) { return key.substr(0, key.rfind('.')); }

// Shortest form that reads back to the same double; TOML needs a '.' or an exponent in a float.
std::string format_real(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  std::string text(buffer, result.ptr);
  if (text.find_first_of(".e") == std::string::npos) text += ".0";
  return text;
}

std::string format_value(const Target& target) {
  struct Formatter {
    std::string operator()(const double* v) const { return format_real(*v); }
    std::string operator()(const int* v) const { return std::to_string(*v); }
    std::string operator()(const long* v) const { return std::to_string(*v); }
    std::string operator()(const bool* v) const { return *v ? "true" : "false"; }
    std::string operator()(const std::uint64_t* v) const { return std::to_string(*v); }
    std::string operator()(const Reals& r) const {
      std::string text = "[";
      for (std::size_t i = 0; i < r.size; ++i) text += (i ? ", " : "") + format_real(r.data[i]);
      return text + "]";
    }
    std::string operator()(const Choice& c) const { return "\"" + c.words.at(static_cast<std::size_t>(c.get())) + "\""; }
    std::string operator()(const Selection& c) const {
      std::string text = "[";
      for (std::size_t i = 0; i < c.words->size(); ++i)
        if ((*c.chosen)[i]) text += (text.size() > 1 ? ", \"" : "\"") + std::string((*c.words)[i]) + "\"";
      return text + "]";
    }
  };
  return std::visit(Formatter{}, target);
}

// Levenshtein distance, for the suggestion after an unknown key.
std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// toml++ parses, and frees, nested tables and arrays recursively: a file nested tens of
// thousands deep (a 100 KB line of dotted keys) overflows the stack. A scenario is three
// levels deep; this scan refuses anything deeper than kMaxNesting before the parser sees it.
constexpr int kMaxNesting = 32;

// Where `text` first nests keys, tables or arrays more than kMaxNesting deep ("line:column"),
// or std::nullopt. A small TOML lexer: strings and comments are skipped; a dot counts in a key
// (a dotted key or table header), not in a value (a number's decimal point).
std::optional<std::string> find_excessive_nesting(std::string_view text) {
  std::vector<char> open;  // 'h' a table header, '[' an array, '{' an inline table
  bool in_key = true;      // a key is being read (else a value)
  int dots = 0;
  std::size_t line = 1, line_start = 0;
  auto here = [&](std::size_t i) { return std::to_string(line) + ":" + std::to_string(i - line_start + 1); };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char ch = text[i];
    if (ch == '\n') {
      ++line, line_start = i + 1;
      if (open.empty()) in_key = true, dots = 0;
    } else if (ch == '#') {
      while (i + 1 < text.size() && text[i + 1] != '\n') ++i;
    } else if (ch == '"' || ch == '\'') {
      const bool multiline = text.compare(i, 3, std::string(3, ch)) == 0;
      const std::string_view close = multiline ? std::string_view(ch == '"' ? "\"\"\"" : "'''")
                                               : std::string_view(ch == '"' ? "\"" : "'");
      i += multiline ? 3 : 1;
      while (i < text.size() && text.compare(i, close.size(), close) != 0) {
        if (text[i] == '\\' && ch == '"') ++i;  // an escape in a basic string
        if (i < text.size() && text[i] == '\n') ++line, line_start = i + 1;
        ++i;
      }
      i += close.size() - 1;
    } else if (ch == '.' && in_key) {
      if (++dots > kMaxNesting) return here(i);
    } else if (ch == '=' && in_key) {
      in_key = false, dots = 0;
    } else if (ch == '[' || ch == '{') {
      open.push_back(ch == '{' ? '{' : in_key ? 'h' : '[');
      if (static_cast<int>(open.size()) > kMaxNesting) return here(i);
      if (ch == '{') in_key = true, dots = 0;
    } else if ((ch == ']' || ch == '}') && !open.empty()) {
      open.pop_back();
      in_key = !open.empty() && open.back() == 'h';
    } else if (ch == ',' && !open.empty() && open.back() == '{') {
      in_key = true, dots = 0;
    }
  }
  return std::nullopt;
}

std::string position_of(const toml::source_region& region) {
  return std::to_string(region.begin.line) + ":" + std::to_string(region.begin.column);
}

class Reader {
 public:
  Reader(const std::string& source, EhssScenario& scenario) : source_(source), keys_(keys_of(scenario)) {
    for (const Key& key : keys_) {
      // Every section and its parents are tables a file may hold.
      for (std::string section = section_of(key.name); !section.empty();
           section = section.find('.') == std::string::npos ? "" : section_of(section))
        sections_.push_back(section);
    }
  }

  [[noreturn]] void fail(const toml::source_region& region, const std::string& key, const std::string& why) const {
    throw EhssScenarioFileError(source_ + ":" + position_of(region) + ": " + key + ": " + why);
  }

  // Checks every key of `table` (at dotted `prefix`) and applies the known ones.
  void apply(const toml::table& table, const std::string& prefix, std::map<std::string, std::string>& positions) {
    for (auto&& [name, node] : table) {
      const std::string key = prefix.empty() ? std::string(name.str()) : prefix + "." + std::string(name.str());
      if (node.is_table()) {
        if (std::find(sections_.begin(), sections_.end(), key) == sections_.end())
          fail(name.source(), key, "unknown table" + suggestion(key, true));
        apply(*node.as_table(), key, positions);
        continue;
      }
      const auto known = std::find_if(keys_.begin(), keys_.end(), [&](const Key& k) { return k.name == key; });
      if (known == keys_.end()) fail(name.source(), key, "unknown key" + suggestion(key, false));
      positions[key] = position_of(node.source());
      set(*known, node);
    }
  }

 private:
  std::string suggestion(const std::string& key, bool table) const {
    const std::vector<std::string>* candidates = &sections_;
    std::vector<std::string> names;
    if (!table) {
      for (const Key& k : keys_) names.push_back(k.name);
      candidates = &names;
    }
    std::string best;
    std::size_t best_distance = 3;  // a typo, not another word
    for (const std::string& candidate : *candidates) {
      const std::size_t distance = edit_distance(key, candidate);
      if (distance < best_distance) best_distance = distance, best = candidate;
    }
    // The same name in another table ("plant.gamma" for "controller.gamma").
    if (best.empty()) {
      const std::string leaf = key.substr(key.rfind('.') + 1);
      for (const std::string& candidate : *candidates)
        if (candidate.size() > leaf.size() && candidate.compare(candidate.size() - leaf.size(), leaf.size(), leaf) == 0 &&
            candidate[candidate.size() - leaf.size() - 1] == '.') {
          best = candidate;
          break;
        }
    }
    return best.empty() ? std::string(" (docs/scenario-files.md lists the keys; ehss_sim --print-scenario writes them all)")
                        : " (did you mean " + best + "?)";
  }

  double real(const toml::node& node, const std::string& key) const {
    double value = 0.0;
    if (const auto* f = node.as_floating_point())
      value = f->get();
    else if (const auto* i = node.as_integer())
      value = static_cast<double>(i->get());
    else
      fail(node.source(), key, "expected a number, got " + type_name(node));
    if (!std::isfinite(value)) fail(node.source(), key, "must be a finite number");
    // As a flag's text is read (strtod's ERANGE): a subnormal would silently lose its digits.
    if (value != 0.0 && std::abs(value) < std::numeric_limits<double>::min())
      fail(node.source(), key, "is out of range (beyond what a double holds)");
    return value;
  }

  std::int64_t integer(const toml::node& node, const std::string& key, std::int64_t lo, std::int64_t hi) const {
    const auto* i = node.as_integer();
    if (i == nullptr) fail(node.source(), key, "expected an integer, got " + type_name(node));
    if (i->get() < lo || i->get() > hi)
      fail(node.source(), key, "must be an integer from " + std::to_string(lo) + " to " + std::to_string(hi) +
                                   ", got " + std::to_string(i->get()));
    return i->get();
  }

  static std::string type_name(const toml::node& node) {
    switch (node.type()) {
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a number";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::array: return "an array";
      case toml::node_type::table: return "a table";
      default: return "a date or time";
    }
  }

  void set(const Key& key, const toml::node& node) const {
    const std::string& name = key.name;
    struct Setter {
      const Reader& reader;
      const toml::node& node;
      const std::string& name;
      void operator()(double* v) const { *v = reader.real(node, name); }
      void operator()(int* v) const {
        *v = static_cast<int>(reader.integer(node, name, std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
      }
      void operator()(long* v) const {
        *v = static_cast<long>(reader.integer(node, name, std::numeric_limits<long>::min(), std::numeric_limits<long>::max()));
      }
      void operator()(bool* v) const {
        const auto* b = node.as_boolean();
        if (b == nullptr) reader.fail(node.source(), name, "expected true or false, got " + type_name(node));
        *v = b->get();
      }
      void operator()(std::uint64_t* v) const {
        *v = static_cast<std::uint64_t>(reader.integer(node, name, 0, std::numeric_limits<std::int64_t>::max()));
      }
      void operator()(const Reals& r) const {
        const auto* array = node.as_array();
        if (array == nullptr || array->size() != r.size)
          reader.fail(node.source(), name, "expected an array of " + std::to_string(r.size) + " numbers, got " +
                                               (array ? "an array of " + std::to_string(array->size()) : type_name(node)));
        for (std::size_t i = 0; i < r.size; ++i) r.data[i] = reader.real(*array->get(i), name + "[" + std::to_string(i) + "]");
      }
      void operator()(const Choice& c) const {
        const auto* text = node.as_string();
        std::string words;
        for (const std::string& w : c.words) words += (words.empty() ? "\"" : " or \"") + w + "\"";
        if (text == nullptr) reader.fail(node.source(), name, "expected " + words + ", got " + type_name(node));
        const auto found = std::find(c.words.begin(), c.words.end(), text->get());
        if (found == c.words.end()) reader.fail(node.source(), name, "expected " + words + ", got \"" + text->get() + "\"");
        c.set(static_cast<int>(found - c.words.begin()));
      }
      void operator()(const Selection& c) const {
        std::string words;
        for (const char* w : *c.words) words += (words.empty() ? "\"" : ", \"") + std::string(w) + "\"";
        const auto* array = node.as_array();
        if (array == nullptr)
          reader.fail(node.source(), name, "expected an array of names from " + words + ", got " + type_name(node));
        std::array<bool, 5> chosen{};
        for (std::size_t i = 0; i < array->size(); ++i) {
          const auto* text = array->get(i)->as_string();
          const auto found = text ? std::find_if(c.words->begin(), c.words->end(),
                                                 [&](const char* w) { return text->get() == w; })
                                  : c.words->end();
          if (found == c.words->end())
            reader.fail(array->get(i)->source(), name, "expected names from " + words + ", got " +
                                                           (text ? "\"" + text->get() + "\"" : type_name(*array->get(i))));
          const std::size_t index = static_cast<std::size_t>(found - c.words->begin());
          if (chosen[index]) reader.fail(array->get(i)->source(), name, "\"" + text->get() + "\" is named twice");
          chosen[index] = true;
        }
        *c.chosen = chosen;
      }
    };
    std::visit(Setter{*this, node, name}, key.target);
  }

  std::string source_;
  std::vector<Key> keys_;
  std::vector<std::string> sections_;
};

}  // namespace

std::string EhssScenarioFile::where(const std::string& key) const {
  const auto found = positions.find(key);
  return found == positions.end() ? path + ": " + key : path + ":" + found->second + ": " + key;
}

EhssScenarioFile parse_ehss_scenario(const std::string& text, const std::string& source,
                                     std::optional<EhssCase> reference_case) {
  if (const auto where = find_excessive_nesting(text))
    throw EhssScenarioFileError(source + ":" + *where + ": keys, tables or arrays nested more than " +
                                std::to_string(kMaxNesting) + " levels deep: not a scenario file");
  toml::table table;
  try {
    table = toml::parse(text, source);
  } catch (const toml::parse_error& error) {
    throw EhssScenarioFileError(source + ":" + position_of(error.source()) + ": " + std::string(error.description()));
  }
  EhssScenarioFile file;
  file.path = source;
  // The defaults are the reference case's: read it first (a bad value is refused below, with
  // its position, like every other key).
  EhssCase chosen = EhssCase::step;
  if (reference_case)
    chosen = *reference_case;
  else if (table["reference"]["case"].value_or(std::string()) == "sine")
    chosen = EhssCase::sine;
  file.scenario = EhssScenario::defaults(chosen);
  Reader reader(source, file.scenario);
  reader.apply(table, "", file.positions);
  if (reference_case) file.scenario.reference_case = *reference_case;
  if (const auto problem = find_ehss_scenario_problem(file.scenario))
    throw EhssScenarioFileError(file.where(problem->field) + ": " + problem->message);
  return file;
}

EhssScenarioFile read_ehss_scenario_file(const std::string& path, std::optional<EhssCase> reference_case) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw EhssScenarioFileError(path + ": is a folder, not a scenario file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw EhssScenarioFileError(path + ": cannot open: " + std::strerror(errno));
  // Bounded: a device such as /dev/zero must be refused, not read until memory runs out.
  std::string text(kMaxScenarioFileBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw EhssScenarioFileError(path + ": cannot read: " + std::strerror(errno));
  if (in.gcount() > static_cast<std::streamsize>(kMaxScenarioFileBytes))
    throw EhssScenarioFileError(path + ": larger than 1 MiB, not a scenario file");
  text.resize(static_cast<std::size_t>(in.gcount()));
  return parse_ehss_scenario(text, path, reference_case);
}

void write_ehss_scenario(std::ostream& out, const EhssScenario& scenario) {
  EhssScenario copy = scenario;
  out << "# ehss_sim scenario file (docs/scenario-files.md). Every key is optional: a missing key keeps\n"
         "# its default, an unknown key is an error. Run it with: ehss_sim --scenario FILE; flags given\n"
         "# on the command line override the file.\n";
  std::string section;
  for (const Key& key : keys_of(copy)) {
    const std::string key_section = section_of(key.name);
    if (key_section != section) {
      section = key_section;
      out << "\n# " << section_comment(section) << "\n[" << section << "]\n";
    }
    out << key.name.substr(section.size() + 1) << " = " << format_value(key.target);
    if (!key.comment.empty()) out << "  # " << key.comment;
    out << "\n";
  }
}

}  // namespace backstep::sim
