// CommandHold: the actuator's side of a sampled-data loop. The command computed at sample k
// reaches the plant at sample k + d (d samples of computation delay), limited to ±limit, and is
// held until the next one arrives; before the first computed command arrives the plant receives
// the initial command. The loop that drives the plant and a controller that must know what the
// plant received (the modular design's identifier, its Kalman filter) hold the same ring.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace backstep::sim {

class CommandHold {
 public:
  /// `delay_samples` ≥ 0, `limit` > 0 (+inf = none), |initial_command| ≤ limit, else
  /// std::invalid_argument.
  CommandHold(int delay_samples, double limit, double initial_command)
      : ring_(checked_length(delay_samples, limit, initial_command), initial_command), limit_(limit) {}

  /// The command the plant receives now: from the last push() to the next one (before the
  /// first push, the initial command).
  double applied() const { return ring_[next_]; }
  /// Is applied() at the limit (the actuator saturated)?
  bool applied_at_limit() const { return std::abs(applied()) >= limit_; }

  /// Takes the command computed at the sample at time t (s). A non-finite command is refused
  /// with std::runtime_error naming t, before it can reach the plant.
  void push(double t, double computed) {
    if (!std::isfinite(computed)) {
      std::ostringstream message;
      message << "the controller returned a non-finite command at t = " << t << " s";
      throw std::runtime_error(message.str());
    }
    ring_[next_] = std::clamp(computed, -limit_, limit_);
    next_ = (next_ + 1) % ring_.size();
  }

 private:
  static std::size_t checked_length(int delay_samples, double limit, double initial_command) {
    if (delay_samples < 0) throw std::invalid_argument("CommandHold: the delay (samples) must be >= 0");
    if (!(limit > 0.0)) throw std::invalid_argument("CommandHold: the command limit must be positive");
    if (!std::isfinite(initial_command) || std::abs(initial_command) > limit)
      throw std::invalid_argument("CommandHold: the initial command must be finite and within the limit");
    return static_cast<std::size_t>(delay_samples) + 1;
  }

  std::vector<double> ring_;  // the last d + 1 commands, sized once
  std::size_t next_ = 0;      // the slot applied now, overwritten by the next push
  double limit_;
};

}  // namespace backstep::sim
