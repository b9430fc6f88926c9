// Scenario files: the scenario's fields (ehss_scenario_schema.hpp) drive the reader, the writer
// and the list of known keys, so the three cannot drift apart.
#include "backstep/scenarios/ehss_scenario_file.hpp"

#include "backstep/scenarios/ehss_scenario_schema.hpp"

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

namespace backstep::scenarios {
namespace {

// Every key with its comment is about 5 KB; a file near this limit is not a scenario.
constexpr std::size_t kMaxScenarioFileBytes = 1 << 20;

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
  Reader(const std::string& source, EhssScenario& scenario) : source_(source), fields_(ehss_scenario_fields(scenario)) {
    for (const EhssField& field : fields_) {
      // Every section and its parents are tables a file may hold.
      for (std::string section = section_of(field.key); !section.empty();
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
      const EhssField* known = find_ehss_field(fields_, key);
      if (known == nullptr) fail(name.source(), key, "unknown key" + suggestion(key, false));
      positions[key] = position_of(node.source());
      set(*known, node);
    }
  }

 private:
  std::string suggestion(const std::string& key, bool table) const {
    const std::vector<std::string>* candidates = &sections_;
    std::vector<std::string> names;
    if (!table) {
      for (const EhssField& field : fields_) names.push_back(field.key);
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

  void set(const EhssField& field, const toml::node& node) const {
    const std::string& name = field.key;
    struct Setter {
      const Reader& reader;
      const toml::node& node;
      const std::string& name;
      void operator()(const EhssRealValue& r) const {
        if (!r.is_array) {
          *r.data = reader.real(node, name);
          return;
        }
        const auto* array = node.as_array();
        if (array == nullptr || array->size() != r.size)
          reader.fail(node.source(), name, "expected an array of " + std::to_string(r.size) + " numbers, got " +
                                               (array ? "an array of " + std::to_string(array->size()) : type_name(node)));
        for (std::size_t i = 0; i < r.size; ++i)
          r.data[i] = reader.real(*array->get(i), name + "[" + std::to_string(i + 1) + "]");
      }
      void operator()(const EhssIntegerValue& i) const { i.set(reader.integer(node, name, i.lo, i.hi)); }
      void operator()(const EhssBooleanValue& b) const {
        const auto* value = node.as_boolean();
        if (value == nullptr) reader.fail(node.source(), name, "expected true or false, got " + type_name(node));
        *b.value = value->get();
      }
      void operator()(const EhssChoiceValue& c) const {
        const auto* text = node.as_string();
        std::string words;
        for (const std::string& w : c.words) words += (words.empty() ? "\"" : " or \"") + w + "\"";
        if (text == nullptr) reader.fail(node.source(), name, "expected " + words + ", got " + type_name(node));
        const auto found = std::find(c.words.begin(), c.words.end(), text->get());
        if (found == c.words.end()) reader.fail(node.source(), name, "expected " + words + ", got \"" + text->get() + "\"");
        c.set(static_cast<int>(found - c.words.begin()));
      }
      void operator()(const EhssSelectionValue& c) const {
        std::string words;
        for (const char* w : *c.names) words += (words.empty() ? "\"" : ", \"") + std::string(w) + "\"";
        const auto* array = node.as_array();
        if (array == nullptr)
          reader.fail(node.source(), name, "expected an array of names from " + words + ", got " + type_name(node));
        std::array<bool, 5> chosen{};
        for (std::size_t i = 0; i < array->size(); ++i) {
          const auto* text = array->get(i)->as_string();
          const auto found = text ? std::find_if(c.names->begin(), c.names->end(),
                                                 [&](const char* w) { return text->get() == w; })
                                  : c.names->end();
          if (found == c.names->end())
            reader.fail(array->get(i)->source(), name, "expected names from " + words + ", got " +
                                                           (text ? "\"" + text->get() + "\"" : type_name(*array->get(i))));
          const std::size_t index = static_cast<std::size_t>(found - c.names->begin());
          if (chosen[index]) reader.fail(array->get(i)->source(), name, "\"" + text->get() + "\" is named twice");
          chosen[index] = true;
        }
        *c.chosen = chosen;
      }
    };
    std::visit(Setter{*this, node, name}, field.value);
  }

  std::string source_;
  std::vector<EhssField> fields_;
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
  for (const EhssField& field : ehss_scenario_fields(copy)) {
    const std::string key_section = section_of(field.key);
    if (key_section != section) {
      section = key_section;
      out << "\n# " << section_comment(section) << "\n[" << section << "]\n";
    }
    out << field.key.substr(section.size() + 1) << " = " << field.toml();
    if (!field.help.empty()) out << "  # " << field.help;
    out << "\n";
  }
}

}  // namespace backstep::scenarios
