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
      const std::string range = ehss_integer_range_text(i.lo, static_cast<unsigned long long>(i.hi));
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
      return "must be " + ehss_integer_range_text(i->lo, static_cast<unsigned long long>(i->hi)) + ", got " +
             std::to_string(static_cast<unsigned long long>(v));
    return ehss_integer_range_problem(v, i->lo, i->hi);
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

std::string ehss_integer_range_text(long long lo, unsigned long long hi) {
  if (lo == 1 && hi == static_cast<unsigned long long>(LLONG_MAX)) return "a positive integer";
  return "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
}

std::optional<std::string> ehss_integer_range_problem(long long value, long long lo, long long hi) {
  if (value >= lo && value <= hi) return std::nullopt;
  return "must be " + ehss_integer_range_text(lo, static_cast<unsigned long long>(hi)) + ", got " +
         std::to_string(value);
}

}  // namespace backstep::scenarios
