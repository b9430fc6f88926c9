// Scenario files: an EhssScenario as TOML (docs/scenario-files.md). The rig's physical
// parameters in SI units under the names of ehss::PhysicalParameters, the controller's nominal
// model, the design, the reference and the simulation settings; every key optional (a missing
// key keeps its default), every unknown key refused.
#pragma once

#include <iosfwd>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>

#include "backstep/scenarios/ehss_scenario.hpp"

namespace backstep::scenarios {

/// A scenario file that cannot be used. what() reads "file:line:column: key: why" (the key
/// and position when the problem has one, e.g. "rig.toml:7:11: plant.mass_kg: EHSS parameter
/// mass_kg must be positive and finite").
class EhssScenarioFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A scenario read from a file, with where the file set each key.
struct EhssScenarioFile {
  EhssScenario scenario;  ///< the defaults, then every key of the file
  std::string path;       ///< as given (the messages' file name)
  /// "line:column" of every key the file sets, by dotted name ("plant.mass_kg").
  std::map<std::string, std::string> positions;

  /// "path:line:column: key" when the file sets `key`, otherwise "path: key".
  std::string where(const std::string& key) const;
};

/// Parses scenario TOML `text` (`source` names it in messages). The scenario starts as
/// EhssScenario::defaults of the reference case, which is `reference_case` when given (a
/// command line's --case), else the file's reference.case, else step; then every key of the
/// file replaces its default. Throws EhssScenarioFileError for a TOML syntax error, an unknown
/// key (with the nearest known key as a suggestion), a value of the wrong type or size, a
/// non-finite number, or a scenario find_ehss_scenario_problem refuses.
EhssScenarioFile parse_ehss_scenario(const std::string& text, const std::string& source,
                                     std::optional<EhssCase> reference_case = std::nullopt);

/// parse_ehss_scenario on the contents of the file at `path` (EhssScenarioFileError when it
/// cannot be read, is a folder or is larger than 1 MiB).
EhssScenarioFile read_ehss_scenario_file(const std::string& path,
                                         std::optional<EhssCase> reference_case = std::nullopt);

/// Writes `scenario` as a commented scenario file that parse_ehss_scenario reads back to the
/// same scenario (numbers in their shortest round-trip form). Not written: modes_interval_s
/// (an output request of ehss_sim --modes) and the CVODE options a front end never sets
/// (per-component absolute tolerances, linear solver, stop time).
void write_ehss_scenario(std::ostream& out, const EhssScenario& scenario);

}  // namespace backstep::scenarios
