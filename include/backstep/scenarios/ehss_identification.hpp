// Commissioning from a log: the signals a servo drive records (t, u, x_L, P_L, x_v) run through
// the modular design's identifier, and the identified parameters written as the
// [controller_nominal] table of a scenario file, each with its standard deviation.
#pragma once

#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "backstep/ehss/parameters.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"

namespace backstep::scenarios {

/// A drive's log, SI units, one row per controller sample.
struct EhssLog {
  std::vector<double> t_s;             ///< sample times, increasing
  std::vector<double> command_m;       ///< u: the spool command applied from t_k
  std::vector<double> position_m;      ///< x_L
  std::vector<double> load_pressure_pa;  ///< P_L
  std::vector<double> spool_m;         ///< x_v
};

/// A log that cannot be used: what() names the file, the line and the column.
class EhssLogError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Reads a CSV log: a header naming the columns (any order, others ignored), then one row of
/// numbers per sample; lines starting with '#' are comments. The columns t, u, x_L, P_L, x_v are
/// required; a trace of ehss_sim (which holds x_L_meas, P_L_meas, x_v_meas beside the true states)
/// is read from its measured columns. Throws EhssLogError for a missing column, a value that is
/// not a finite number, a time that does not increase, or fewer than 100 rows.
EhssLog read_ehss_log(const std::string& path);

/// One identified physical parameter of [controller_nominal].
struct EhssIdentifiedParameter {
  std::string key;        ///< the scenario file's key ("mass_kg")
  double value = 0.0;     ///< SI
  double sd = 0.0;        ///< its standard deviation (0 for a parameter kept from the nominal)
  bool identified = false;  ///< false: kept from the nominal (not identifiable from the log)
};

/// What identification found.
struct EhssIdentification {
  std::vector<EhssEstimateSummary> estimates;  ///< ϑ per unit (truth: NaN, unknown)
  std::vector<EhssIdentifiedParameter> parameters;  ///< in the order of a scenario file
  ehss::PhysicalParameters nominal;  ///< the identified [controller_nominal]
  long samples = 0;                  ///< rows used
  long skipped_samples = 0;          ///< rows kept out (saturation, and the filters' memory of it)
  double sample_period_s = 0.0;      ///< the log's median period
};

/// Runs the identifier of `scenario` (its controller_nominal as the prior, its modular tuning,
/// the sensors x_L, P_L, x_v with the default sensor σ × sampling.noise_scale and its position
/// resolution, its stroke and command limits) over the log. S, V_t and P_s are kept from the
/// nominal: the log determines only ratios such as S/m, so the others are identified relative
/// to them. Throws std::invalid_argument for a scenario find_ehss_scenario_problem refuses.
EhssIdentification identify_ehss(const EhssScenario& scenario, const EhssLog& log);

/// Writes the identification as a scenario file holding [controller_nominal] (each value with
/// its σ in the comment) and, as comments, the per-unit estimates.
void write_ehss_identification(std::ostream& out, const EhssIdentification& identification,
                               const std::string& log_name);

}  // namespace backstep::scenarios
