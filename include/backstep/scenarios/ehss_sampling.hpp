// The controller as a drive runs it: sampled, on the sensors it has, with their noise and
// resolution, between samples the rig integrated by ARKODE or CVODE.
#pragma once

#include <array>
#include <cstdint>

#include "backstep/ehss/model.hpp"
#include "backstep/ehss/parameters.hpp"
#include "backstep/sim/sampled_loop.hpp"

namespace backstep::scenarios {

/// The controller as an ODE (sample_rate_hz = 0, the thesis' setting) or as it runs on a DSP:
/// sampled at sample_rate_hz on noisy measurements, estimates updated by forward Euler at the
/// samples, the command held between samples and applied delay_samples samples late.
struct EhssSampling {
  double sample_rate_hz = 0.0;  ///< 0: continuous
  int delay_samples = 0;       ///< u computed at t_k is applied from t_{k+D}
  bool noise = false;           ///< the default sensor noise (default_sensor_noise) × noise_scale
  double noise_scale = 1.0;     ///< factor on the default noise's σ
  /// Per measured state (x_L, v_L, P_L, x_v, v_v), a factor on that sensor's σ (0: that sensor
  /// is exact). Which sensor's noise the tracking error comes from is the sensor specification;
  /// the Kalman filter is designed for the full default σ × noise_scale whatever these are.
  std::array<double, 5> noise_channel_scale{1.0, 1.0, 1.0, 1.0, 1.0};
  std::uint64_t seed = 0;       ///< of the noise
  /// Which states a sampled controller reads (x_L, v_L, P_L, x_v, v_v): by default what a servo
  /// drive has, the position, the load pressure and the spool position; the designs with a
  /// Kalman filter estimate the rest (the thesis design reads every state: it needs all five).
  std::array<bool, 5> sensors{true, false, true, true, false};
  /// Resolution of the position sensor (m; an encoder's count), 0 = none. Applied with or
  /// without noise.
  double position_resolution_m = 1e-6;
  /// Resolution of the load pressure sensor (Pa; its ADC's count), 0 = none.
  double pressure_resolution_pa = 0.0;
  /// What integrates the rig between samples: ARKODE's explicit Runge–Kutta method, or CVODE's
  /// BDF (continuous runs always use CVODE). The tolerances are simulation.cvode's either way.
  sim::PieceIntegrator integrator = sim::PieceIntegrator::arkode;
  bool sampled() const { return sample_rate_hz > 0.0; }  ///< a sample rate is set
};

/// The default sensor noise, σ of one sample: x_L 1 µm, v_L 1 mm/s, P_L 0.1 % of the (nominal)
/// supply pressure, x_v 1 µm, v_v 1 mm/s.
ehss::PhysicalState default_sensor_noise(const ehss::PhysicalParameters& nominal);

/// The sensors' names, in the state's order: x_L, v_L, P_L, x_v, v_v.
const std::array<const char*, 5>& ehss_sensor_names();
/// Every sensor.
constexpr std::array<bool, 5> kEveryEhssSensor{true, true, true, true, true};

}  // namespace backstep::scenarios
