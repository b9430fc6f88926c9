// What a sampled controller reads instead of the true state: the states its sensors measure,
// each with Gaussian noise from a seeded generator, then optional quantization (an encoder's or
// ADC's resolution).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "backstep/argument_checks.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::sim {

using backstep::every_state;

/// Standard normal deviates from a 64-bit Mersenne Twister by the Box–Muller transform. Written
/// out (not std::normal_distribution, whose algorithm the standard leaves to the library) so
/// that a seed gives the same numbers with every compiler and standard library.
class PortableNormal {
 public:
  explicit PortableNormal(std::uint64_t seed) : engine_(seed) {}

  double operator()() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    // u1 in (0, 1] so that log(u1) is finite; u2 in [0, 1).
    const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 6.283185307179586476925 * u2;
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// measured = quantize(x + σ ∘ ξ), ξ ~ N(0, I) drawn afresh at every call; a state without a
/// sensor reads NaN ("not measured": a consumer must not use it). Every channel draws its deviate
/// even when its σ is 0 or it has no sensor, so one channel's noise does not depend on another's
/// settings.
template <int N>
class MeasurementModel {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;

  struct Options {
    Vector noise_sd = Vector::Zero();  ///< σ per channel, in the state's units; 0 = exact
    Vector quantum = Vector::Zero();   ///< resolution per channel (round to nearest); 0 = none
    std::array<bool, N> measured = every_state<N>();  ///< which states have a sensor
    std::uint64_t seed = 0;
  };

  /// Exact measurements.
  MeasurementModel() : MeasurementModel(Options{}) {}
  /// Throws std::invalid_argument naming the first σ or quantum that is negative or not finite.
  explicit MeasurementModel(const Options& options) : options_(options), normal_(options.seed) {
    checks::require_non_negative_entries(options.noise_sd, "MeasurementModel: noise_sd");
    checks::require_non_negative_entries(options.quantum, "MeasurementModel: quantum");
  }

  Vector measure(const Vector& x) {
    Vector measured;
    for (int i = 0; i < N; ++i) {
      const double noisy = x(i) + options_.noise_sd(i) * normal_();
      const double q = options_.quantum(i);
      measured(i) = !options_.measured[i] ? std::numeric_limits<double>::quiet_NaN()
                    : q > 0.0             ? q * std::nearbyint(noisy / q)
                                          : noisy;
    }
    return measured;
  }

  const Options& options() const { return options_; }

  /// The same sensors read once more: a model whose noise comes from a stream of its own (its
  /// seed is the SplitMix64 hash of this one's), as a second conversion of each sensor within
  /// the sample period is, given noise that is white at that rate.
  MeasurementModel second_conversion() const {
    Options second = options_;
    std::uint64_t z = options_.seed + 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    second.seed = z ^ (z >> 31);
    return MeasurementModel(second);
  }

 private:
  Options options_;
  PortableNormal normal_;
};

}  // namespace backstep::sim
