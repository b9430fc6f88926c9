// The FMU of the EHSS's sampled controller (any tuning-function design: thesis, robust,
// modular). At each communication point t_k it reads the measured signals (inputs) and, when
// an output is first asked for there or at the step, takes the sample: the command and the
// estimates it outputs belong to t_k (direct feedthrough, as a drive computes within its
// sample). Its communication step is the sample period.
#include <memory>
#include <optional>
#include <string>

#include "backstep/scenarios/ehss_units.hpp"
#include "ehss_fmu.hpp"

namespace backstep::fmi {
namespace {

constexpr const char* kMeasuredNames[5] = {"x_L_meas", "v_L_meas", "P_L_meas", "x_v_meas", "v_v_meas"};
constexpr const char* kMeasuredMeanings[5] = {"measured load position (m)", "measured load velocity (m/s)",
                                              "measured load pressure (Pa)", "measured spool position (m)",
                                              "measured spool velocity (m/s)"};
constexpr const char* kEstimateNames[11] = {"theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat",
                                            "theta5_hat", "theta6_hat", "b2_hat",     "b3_hat",
                                            "rho2_hat",   "rho3_hat",   "rho5_hat"};
constexpr const char* kIdentificationNames[10] = {"theta1_sd", "theta2_sd", "theta3_sd", "theta4_sd", "theta5_sd",
                                                  "theta6_sd", "b2_sd",     "b3_sd",     "b5_sd",     "b5_hat"};

class ControllerSlave final : public EhssScenarioSlave {
 public:
  ControllerSlave() {
    for (int i = 0; i < 5; ++i)
      add_real_input(kMeasuredNames[i], std::string(kMeasuredMeanings[i]) +
                                            "; read only where sampling.sensors has the sensor",
                     &measured_(i));
    add_real_output("y_r", "the reference at the sample (m)", [this] { return report().reference_m; });
    add_real_output("u", "the spool command the plant receives from this sample on: delayed and limited (m)",
                    [this] { return report().applied_command_m; });
    add_real_output("u_computed", "the spool command this sample computed (m)",
                    [this] { return report().computed_command_m; });
    for (std::size_t j = 0; j < 11; ++j)
      add_real_output(kEstimateNames[j], "the law's estimate after the sample (per unit)",
                      [this, j] { return report().estimates[j]; });
    for (std::size_t j = 0; j < 10; ++j)
      add_real_output(kIdentificationNames[j],
                      j < 9 ? "the identifier's standard deviation of the estimate (per unit; 0: not the modular design)"
                            : "the identifier's estimate of b5 (per unit; 0: not the modular design)",
                      [this, j] { return report().identification[j]; });
  }

  void initialize() override {
    unit_.emplace(scenario());
    points_.restart();
  }

  void step(double t, double h) override {
    check_step(t, h, points_.time_s(sample_period_s()));
    take_sample();
    points_.advance();
  }

 private:
  // The sample of this communication point, taken once.
  void take_sample() {
    if (!unit_) return;
    points_.take_once([this] { unit_->sample(points_.time_s(sample_period_s()), measured_); });
  }
  const scenarios::EhssControllerReport& report() {
    take_sample();
    return unit_ ? unit_->report() : empty_;
  }

  ehss::PhysicalState measured_ = ehss::PhysicalState::Zero();
  std::optional<scenarios::EhssControllerUnit> unit_;
  CommunicationPoints points_;
  scenarios::EhssControllerReport empty_;
};

}  // namespace

BACKSTEP_EHSS_FMU(ControllerSlave, "backstep_ehss_controller",
                  "The sampled adaptive backstepping controller of the electro-hydraulic servo system "
                  "(backstep): design thesis, robust or modular, parameters as in a scenario file")

}  // namespace backstep::fmi
