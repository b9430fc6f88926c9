// Checks of options and arguments, worded one way everywhere: what is required of which entry,
// entries counted from 1 as the math counts them (c_1, b_2, "kappa_w entry 3"), and the value
// that was given. The analogue of Drake's DRAKE_THROW_UNLESS, with the requirement spelled out.
#pragma once

#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace backstep::checks {

/// The shortest text that reads back as `value` ("nan", "inf", "-inf" for those).
inline std::string text_of(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char text[32];
  return std::string(text, std::to_chars(text, text + sizeof text, value).ptr);
}

/// "name entry k": the entry at 0-based `index` of a vector, counted from 1.
inline std::string entry(const std::string& name, int index) {
  return name + " entry " + std::to_string(index + 1);
}

/// Throws std::invalid_argument(message) unless `condition`.
inline void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument(message);
}

/// Throws "what must be positive and finite, got v" unless v > 0 and finite.
inline void require_positive(double value, const std::string& what) {
  require(value > 0.0 && std::isfinite(value), what + " must be positive and finite, got " + text_of(value));
}

/// Throws "what must be >= 0 and finite, got v" unless v >= 0 and finite.
inline void require_non_negative(double value, const std::string& what) {
  require(value >= 0.0 && std::isfinite(value), what + " must be >= 0 and finite, got " + text_of(value));
}

/// require_positive on every entry of a vector, each named `entry(name, i)`.
template <class Vector>
void require_positive_entries(const Vector& values, const std::string& name) {
  for (int i = 0; i < static_cast<int>(values.size()); ++i) require_positive(values(i), entry(name, i));
}

/// require_non_negative on every entry of a vector, each named `entry(name, i)`.
template <class Vector>
void require_non_negative_entries(const Vector& values, const std::string& name) {
  for (int i = 0; i < static_cast<int>(values.size()); ++i) require_non_negative(values(i), entry(name, i));
}

/// Optional names of a system's n states, for messages: all n or none (`where` names the option).
inline void require_all_or_no_names(const std::vector<std::string>& names, int n, const std::string& where) {
  if (!names.empty() && names.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument(where + " must name all " + std::to_string(n) + " states, got " +
                                std::to_string(names.size()));
}

/// State i's name, or `fallback` followed by i + 1 when there are none.
inline std::string state_label(const std::vector<std::string>& names, int i, const std::string& fallback) {
  return names.empty() ? fallback + std::to_string(i + 1) : names[static_cast<std::size_t>(i)];
}

}  // namespace backstep::checks
