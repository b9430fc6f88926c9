// The fields of an EhssScenario, each described once: its scenario-file key (also the field's
// id in every refusal), ehss_sim's flag, the Python keyword, its help text with the unit, and
// the values it admits. The scenario file's reader and writer, ehss_sim's flags and --help,
// the Python keywords and the per-field rules of find_ehss_scenario_problem are all driven by
// this one list (docs/architecture.md: "where a new field goes").
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "backstep/scenarios/ehss_scenario.hpp"

namespace backstep::scenarios {

/// Which finite numbers a real field admits.
enum class EhssRealRule {
  any,           ///< every finite number
  positive,      ///< > 0
  non_negative,  ///< >= 0
  at_least_one,  ///< >= 1 (a box factor)
  fraction,      ///< in [0, 1)
};

/// A real number (`size` = 1, written as a number) or a fixed-size array of them.
struct EhssRealValue {
  double* data;
  std::size_t size;
  bool is_array;
  EhssRealRule rule;
};

/// An integer in [lo, hi]. An unsigned member's value is get()'s bits read as unsigned.
struct EhssIntegerValue {
  std::function<long long()> get;
  std::function<void(long long)> set;
  long long lo, hi;
  bool is_unsigned;
};

/// true or false (a flag spells them on / off).
struct EhssBooleanValue {
  bool* value;
};

/// One of a few words, stored as an enum.
struct EhssChoiceValue {
  std::vector<std::string> words;
  std::function<int()> get;
  std::function<void(int)> set;
};

/// A subset of a few names (a flag: "a,b" or "all"), stored as one flag per name.
struct EhssSelectionValue {
  const std::array<const char*, 5>* names;
  std::array<bool, 5>* chosen;
};

using EhssFieldValue =
    std::variant<EhssRealValue, EhssIntegerValue, EhssBooleanValue, EhssChoiceValue, EhssSelectionValue>;

/// A field's value refused. what() is the reason without the field's name ("must be positive,
/// got 0"); key() is the field's key. Each front end names the field its own way.
class EhssFieldError : public std::invalid_argument {
 public:
  EhssFieldError(std::string key, const std::string& why) : std::invalid_argument(why), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

/// One field of one scenario: a view of the scenario's member, valid while the scenario lives.
struct EhssField {
  std::string key;   ///< the scenario file's dotted key ("sampling.sample_rate_hz"), the field's id
  std::string flag;  ///< ehss_sim's flag without "--" ("sample-rate"); empty: only a file sets it
  std::string help;  ///< what it means, with its unit
  EhssFieldValue value;

  /// The Python keyword: the flag with '_' for '-' (empty when the field has no flag).
  std::string keyword() const;
  /// The value as a flag writes it: "100,100,50,50,50", "on", "x_L,P_L,x_v", "1e-08".
  std::string text() const;
  /// The value as a scenario file (TOML) writes it: "[100.0, ...]", "true", "\"sine\"".
  std::string toml() const;
  /// Sets the value from a flag's text, read one way everywhere: decimal numbers only (no hex,
  /// "inf" or spaces), nothing out of a double's range, integers without a fraction, reals
  /// comma-separated for an array, a choice's word, on / off, a selection's names or "all".
  /// Throws EhssFieldError saying what is wrong; the rule is then checked by rule_problem().
  void set_text(const std::string& text) const;
  /// Why the value breaks the field's own rule (finite, its sign or range, an integer's range),
  /// or std::nullopt. Array entries are numbered from 1.
  std::optional<std::string> rule_problem() const;
  /// What the field takes, for --help: "NUMBER > 0", "INTEGER in [0,1000000]", "step|sine".
  std::string kind() const;
};

/// Every field of `scenario`, in the order a scenario file writes them. Not fields:
/// modes_interval_s (ehss_sim --modes asks for it with an output file) and the CVODE options
/// no front end sets (per-component tolerances, linear solver, stop time).
std::vector<EhssField> ehss_scenario_fields(EhssScenario& scenario);

/// The field of `fields` with this key, flag (without "--") or Python keyword, or nullptr.
const EhssField* find_ehss_field(const std::vector<EhssField>& fields, std::string_view key);
const EhssField* find_ehss_field_by_flag(const std::vector<EhssField>& fields, std::string_view flag);
const EhssField* find_ehss_field_by_keyword(const std::vector<EhssField>& fields, std::string_view keyword);

/// The flag (without "--") that sets the field with this key ("modes" for modes_interval_s), or
/// nullptr when only a file sets it or the key names no field.
const char* ehss_flag_of_field(std::string_view key);

/// A decimal real as every front end reads one (the grammar of EhssField::set_text), or a
/// message saying why `text` is not one.
std::variant<double, std::string> parse_ehss_real(const std::string& text);

/// Whether `text` is a decimal integer as every front end writes one: an optional sign and
/// digits, nothing else (no base prefix, spaces or fraction).
bool is_ehss_decimal_integer(const std::string& text);

/// How every front end names an integer's range: "a positive integer" for [1, LLONG_MAX], else
/// "an integer from lo to hi".
std::string ehss_integer_range_text(long long lo, unsigned long long hi);

/// "must be <range>, got <value>" when `value` lies outside [lo, hi]; nothing inside.
std::optional<std::string> ehss_integer_range_problem(long long value, long long lo, long long hi);

}  // namespace backstep::scenarios
