// Identification from a drive's log: the CSV reader, the identifier run over the rows, and the
// per-unit estimates mapped back to the physical parameters of [controller_nominal] with their σ
// by the delta method.
#include "backstep/scenarios/ehss_identification.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <ostream>
#include <sstream>

#include <Eigen/Core>

#include "backstep/ehss/model.hpp"
#include "ehss_identifier.hpp"

namespace backstep::scenarios {
namespace {

using ehss::ControllerModel;

constexpr long kMinLogRows = 100;
constexpr long kMaxLogRows = 100'000'000;

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t begin = 0;
  while (true) {
    const std::size_t end = line.find(',', begin);
    std::string field = line.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    while (!field.empty() && (field.back() == ' ' || field.back() == '\r')) field.pop_back();
    while (!field.empty() && field.front() == ' ') field.erase(field.begin());
    fields.push_back(field);
    if (end == std::string::npos) return fields;
    begin = end + 1;
  }
}

// The physical parameters a per-unit ϑ = [θ1..θ6, b2, b3, b5] describes, S, V_t, P_s kept from
// `nominal` (the model whose per-unit coordinates ϑ is in).
ehss::PhysicalParameters physical_from(const Eigen::Matrix<double, 9, 1>& v, const ehss::PhysicalParameters& nominal,
                                       const ehss::Scaling& scaling) {
  const double L = scaling.length_m, X = scaling.spool_m, w0 = scaling.rate_rad_s;
  const double ratio = nominal.ram_area_m2 / nominal.mass_kg;  // S*/m* of the coordinates
  ehss::PhysicalParameters p = nominal;
  p.mass_kg = p.ram_area_m2 / (v(6) * ratio);                   // b2 = (S/m)/(S*/m*)
  p.bulk_modulus_pa = -v(2) * w0 * p.total_volume_m3 / (4.0 * ratio * p.ram_area_m2);  // θ3
  p.leakage_m3_per_s_pa = -v(3) * p.total_volume_m3 / (4.0 * p.bulk_modulus_pa);        // θ4
  p.flow_gain_m2_per_s_sqrt_pa = v(7) * p.total_volume_m3 * L * w0 * w0 /
                                 (ratio * 4.0 * p.bulk_modulus_pa * std::sqrt(p.supply_pressure_pa) * X);  // b3
  p.valve_frequency_rad_s = std::sqrt(std::max(0.0, v(8) * w0));  // b5 = ω_e²/ω0
  p.valve_damping = -v(5) / (2.0 * p.valve_frequency_rad_s);    // θ6 = −2ξ_e ω_e
  p.friction_position_n_per_m2 = -v(0) * p.mass_kg * w0 / L;    // θ1 = −ξ1 L/(m ω0)
  p.friction_velocity_n_s2_per_m2 = -v(1) * p.mass_kg / (L * w0);  // θ2 = −ξ2 L ω0/m
  return p;
}

// The keys of [controller_nominal] in a scenario file's order, and each one's value.
struct PhysicalKey {
  const char* key;
  double ehss::PhysicalParameters::*member;
  bool identified;
};
constexpr std::array<PhysicalKey, 11> kKeys{{
    {"ram_area_m2", &ehss::PhysicalParameters::ram_area_m2, false},
    {"total_volume_m3", &ehss::PhysicalParameters::total_volume_m3, false},
    {"bulk_modulus_pa", &ehss::PhysicalParameters::bulk_modulus_pa, true},
    {"leakage_m3_per_s_pa", &ehss::PhysicalParameters::leakage_m3_per_s_pa, true},
    {"flow_gain_m2_per_s_sqrt_pa", &ehss::PhysicalParameters::flow_gain_m2_per_s_sqrt_pa, true},
    {"supply_pressure_pa", &ehss::PhysicalParameters::supply_pressure_pa, false},
    {"mass_kg", &ehss::PhysicalParameters::mass_kg, true},
    {"valve_frequency_rad_s", &ehss::PhysicalParameters::valve_frequency_rad_s, true},
    {"valve_damping", &ehss::PhysicalParameters::valve_damping, true},
    {"friction_position_n_per_m2", &ehss::PhysicalParameters::friction_position_n_per_m2, true},
    {"friction_velocity_n_s2_per_m2", &ehss::PhysicalParameters::friction_velocity_n_s2_per_m2, true},
}};

double median_period(const EhssLog& log) {
  std::vector<double> periods(log.t_s.size() - 1);
  for (std::size_t k = 1; k < log.t_s.size(); ++k) periods[k - 1] = log.t_s[k] - log.t_s[k - 1];
  std::nth_element(periods.begin(), periods.begin() + periods.size() / 2, periods.end());
  return periods[periods.size() / 2];
}

// The identifier's configuration for the log: the modular design's, with the drive's sensors.
EhssScenario identification_scenario(const EhssScenario& scenario, double period_s) {
  EhssScenario s = scenario;
  s.controller_kind = EhssControllerKind::tuning_functions;
  s.design = EhssDesign::modular;
  s.estimates = EhssEstimates::identified;
  s.sampling.sample_rate_hz = 1.0 / period_s;
  s.sampling.noise = true;  // a log is a measurement: its sensors' σ weigh the regressions
  s.sampling.sensors = {true, false, true, true, false};
  s.simulation.duration_s = std::max(s.simulation.duration_s, period_s);
  return s;
}

}  // namespace

EhssLog read_ehss_log(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw EhssLogError(path + ": cannot open: " + std::strerror(errno));
  std::string line;
  long line_number = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line[0] != '#') {
      header = split_fields(line);
      break;
    }
  }
  if (header.empty()) throw EhssLogError(path + ": empty: a log needs a header line naming t, u, x_L, P_L, x_v");
  // An ehss_sim trace: the identifier's own reading where it had one (identifier_reading =
  // separate), else the one reading.
  auto has = [&](const char* name) { return std::find(header.begin(), header.end(), name) != header.end(); };
  const std::string suffix = has("x_L_meas2") ? "_meas2" : has("x_L_meas") ? "_meas" : "";
  const std::array<std::string, 5> wanted{"t", "u", "x_L" + suffix, "P_L" + suffix, "x_v" + suffix};
  std::array<std::size_t, 5> column{};
  for (std::size_t c = 0; c < wanted.size(); ++c) {
    const auto found = std::find(header.begin(), header.end(), wanted[c]);
    if (found == header.end())
      throw EhssLogError(path + ":" + std::to_string(line_number) + ": no column '" + wanted[c] +
                         "' (a log needs t, u, x_L, P_L, x_v)");
    column[c] = static_cast<std::size_t>(found - header.begin());
  }
  EhssLog log;
  std::array<std::vector<double>*, 5> targets{&log.t_s, &log.command_m, &log.position_m, &log.load_pressure_pa,
                                              &log.spool_m};
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line[0] == '#' || line == "\r") continue;
    const std::vector<std::string> fields = split_fields(line);
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    if (fields.size() != header.size())
      throw EhssLogError(where + "expected " + std::to_string(header.size()) + " fields as in the header, got " +
                         std::to_string(fields.size()));
    for (std::size_t c = 0; c < wanted.size(); ++c) {
      const std::string& text = fields[column[c]];
      char* end = nullptr;
      errno = 0;
      const double value = std::strtod(text.c_str(), &end);
      if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(value) || errno == ERANGE)
        throw EhssLogError(where + "column '" + wanted[c] + "': expected a finite number, got '" + text + "'");
      targets[c]->push_back(value);
    }
    const std::size_t k = log.t_s.size();
    if (k > 1 && !(log.t_s[k - 1] > log.t_s[k - 2]))
      throw EhssLogError(where + "time " + fields[column[0]] + " s does not increase (the row before is at " +
                         std::to_string(log.t_s[k - 2]) + " s)");
    if (static_cast<long>(k) > kMaxLogRows)
      throw EhssLogError(where + "more than " + std::to_string(kMaxLogRows) + " rows");
  }
  if (static_cast<long>(log.t_s.size()) < kMinLogRows)
    throw EhssLogError(path + ": " + std::to_string(log.t_s.size()) + " rows; identification needs at least " +
                       std::to_string(kMinLogRows));
  return log;
}

EhssIdentification identify_ehss(const EhssScenario& scenario, const EhssLog& log) {
  if (log.t_s.size() < 2) throw std::invalid_argument("identify_ehss: the log has fewer than two rows");
  const double period = median_period(log);
  const EhssScenario s = identification_scenario(scenario, period);
  if (const auto problem = find_ehss_scenario_problem(s))
    throw std::invalid_argument(problem->field + ": " + problem->message);
  const ControllerModel model(s.controller_nominal, ehss::Scaling{});
  auto identifier = detail::make_ehss_identifier(s, model);
  const ControllerModel::State limit = detail::ehss_model_limit(s, model);
  const double command_limit = s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m
                                                             : std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t k = 0; k < log.t_s.size(); ++k) {
    const ControllerModel::State x = model.to_model(
        ehss::PhysicalState(log.position_m[k], nan, log.load_pressure_pa[k], log.spool_m[k], nan));
    // Row k's u is applied from t_k: the period that ends at t_k ran on row k − 1's.
    const double held_m = k > 0 ? log.command_m[k - 1] : log.command_m[0];
    // The filters start from rest at the first row, which a log need not be at (and the command
    // held before it is unknown): the fit waits out their memory of that start (k = 1 not
    // informative), as it does a sample at a limit.
    const bool informative = k > 1 && std::abs(held_m) < command_limit && std::abs(x(3)) < limit(3);
    identifier.update(x, held_m / model.scaling().spool_m, k > 0 ? log.t_s[k] - log.t_s[k - 1] : period,
                      informative);
  }
  EhssIdentification result;
  result.samples = static_cast<long>(log.t_s.size());
  result.skipped_samples = identifier.skipped_samples();
  result.sample_period_s = period;
  const Eigen::Matrix<double, 9, 1> estimate = identifier.estimate();
  const Eigen::Matrix<double, 9, 9> covariance = identifier.covariance();
  result.estimates = detail::ehss_estimate_summaries(identifier, Eigen::Matrix<double, 9, 1>::Constant(nan));
  // The delta method: σ of each physical parameter from ϑ's covariance through the mapping.
  result.nominal = physical_from(estimate, s.controller_nominal, model.scaling());
  Eigen::Matrix<double, 11, 9> jacobian;
  for (int j = 0; j < 9; ++j) {
    Eigen::Matrix<double, 9, 1> shifted = estimate;
    const double step = 1e-7 * std::max(std::abs(estimate(j)), 1e-12);
    shifted(j) += step;
    const ehss::PhysicalParameters moved = physical_from(shifted, s.controller_nominal, model.scaling());
    for (std::size_t i = 0; i < kKeys.size(); ++i)
      jacobian(static_cast<Eigen::Index>(i), j) = (moved.*(kKeys[i].member) - result.nominal.*(kKeys[i].member)) / step;
  }
  const Eigen::Matrix<double, 11, 11> physical_covariance = jacobian * covariance * jacobian.transpose();
  for (std::size_t i = 0; i < kKeys.size(); ++i) {
    EhssIdentifiedParameter parameter;
    parameter.key = kKeys[i].key;
    parameter.value = result.nominal.*(kKeys[i].member);
    parameter.identified = kKeys[i].identified;
    parameter.sd = std::sqrt(std::max(0.0, physical_covariance(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i))));
    result.parameters.push_back(parameter);
  }
  return result;
}

void write_ehss_identification(std::ostream& out, const EhssIdentification& identification,
                               const std::string& log_name) {
  char text[256];
  out << "# Identified by ehss_sim identify from " << log_name << ": " << identification.samples << " samples at "
      << 1.0 / identification.sample_period_s << " Hz, " << identification.skipped_samples
      << " of them kept out of the fit (saturation).\n"
      << "# Use it as the controller's nominal model: ehss_sim --scenario THIS_FILE (docs/identification.md).\n"
      << "# Per-unit estimates (value ± sigma):\n";
  for (const EhssEstimateSummary& e : identification.estimates) {
    std::snprintf(text, sizeof text, "#   %-6s = %+.6e ± %.2e%s\n", e.name.c_str(), e.value, e.sd,
                  e.at_bound ? "  (on its bound: not identified)" : "");
    out << text;
  }
  out << "\n[controller_nominal]\n";
  for (const EhssIdentifiedParameter& p : identification.parameters) {
    if (p.identified)
      std::snprintf(text, sizeof text, "%s = %.9g  # ± %.3g (1 sigma)\n", p.key.c_str(), p.value, p.sd);
    else
      std::snprintf(text, sizeof text, "%s = %.9g  # kept from the nominal: the log fixes only ratios to it\n",
                    p.key.c_str(), p.value);
    out << text;
  }
}

}  // namespace backstep::scenarios
