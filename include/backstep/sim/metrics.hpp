// Tracking metrics of a sampled error signal e(t_k), as the study tables report them.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <vector>

namespace backstep::sim {

/// Accumulates max |e|, RMS e, |e(end)| and the settling time (the last time |e| exceeds a
/// band) over samples given in time order. The RMS weighs samples equally (uniform grid).
class TrackingMetrics {
 public:
  /// band: |e| above it counts as unsettled; NaN: no settling time (e.g. a sine).
  explicit TrackingMetrics(double settling_band = std::numeric_limits<double>::quiet_NaN())
      : band_(settling_band) {}

  void add(double t, double e) {
    if (count_ > 0 && !(t >= last_time_))
      throw std::invalid_argument("TrackingMetrics: samples must be in time order");
    const double magnitude = std::abs(e);
    max_abs_ = std::max(max_abs_, magnitude);
    sum_squares_ += e * e;
    final_abs_ = magnitude;
    if (!std::isnan(band_) && magnitude > band_) last_outside_ = t;
    last_time_ = t;
    ++count_;
  }

  std::size_t samples() const { return count_; }
  double max_abs() const { return max_abs_; }
  double rms() const { return count_ ? std::sqrt(sum_squares_ / static_cast<double>(count_)) : 0.0; }
  double final_abs() const { return final_abs_; }
  /// Last sample time with |e| > band (0 if never); NaN without a band.
  double settling_time() const {
    return std::isnan(band_) ? std::numeric_limits<double>::quiet_NaN() : last_outside_;
  }

 private:
  double band_;
  double max_abs_ = 0.0;
  double sum_squares_ = 0.0;
  double final_abs_ = 0.0;
  double last_outside_ = 0.0;
  double last_time_ = 0.0;
  std::size_t count_ = 0;
};

/// Quantile q ∈ [0, 1] of `values` by linear interpolation between order statistics.
inline double quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double position = q * static_cast<double>(values.size() - 1);
  const std::size_t below = static_cast<std::size_t>(std::floor(position));
  const std::size_t above = std::min(below + 1, values.size() - 1);
  const double fraction = position - static_cast<double>(below);
  return values[below] + fraction * (values[above] - values[below]);
}

}  // namespace backstep::sim
