// The FMU of the EHSS rig: the scenario's plant (real or matched) integrated over each
// communication step with its input, the spool command, held; its outputs are the state and
// the sensors' readings (noise, resolution and seed as the scenario's sampling gives them) at
// the communication point. Its communication step is the sample period.
#include <memory>
#include <optional>
#include <string>

#include "backstep/scenarios/ehss_units.hpp"
#include "ehss_fmu.hpp"

namespace backstep::fmi {
namespace {

constexpr const char* kStateNames[5] = {"x_L", "v_L", "P_L", "x_v", "v_v"};
constexpr const char* kStateMeanings[5] = {"load position (m)", "load velocity (m/s)", "load pressure (Pa)",
                                           "spool position (m)", "spool velocity (m/s)"};

class PlantSlave final : public EhssScenarioSlave {
 public:
  PlantSlave() {
    add_real_input("u", "the spool command (m), held over the step", &command_m_);
    for (int i = 0; i < 5; ++i)
      add_real_output(kStateNames[i], kStateMeanings[i], [this, i] { return unit_ ? unit_->state()(i) : 0.0; });
    for (int i = 0; i < 5; ++i)
      add_real_output(std::string(kStateNames[i]) + "_meas",
                      std::string("measured ") + kStateMeanings[i] + "; 0 where sampling.sensors has no such sensor",
                      [this, i] { return unit_ && unit_->sensors()[static_cast<std::size_t>(i)] ? unit_->measured()(i) : 0.0; });
  }

  void initialize() override { unit_.emplace(scenario()); }

  void step(double t, double h) override {
    check_step(t, h, unit_->time_s());
    unit_->step(command_m_);
  }

 private:
  double command_m_ = 0.0;
  std::optional<scenarios::EhssPlantUnit> unit_;
};

}  // namespace

BACKSTEP_EHSS_FMU(PlantSlave, "backstep_ehss_plant",
                  "The electro-hydraulic servo system's rig (backstep): 5th-order plant with valve "
                  "dynamics, CVODE or ARKODE inside, sensors with noise; parameters as in a scenario file")

}  // namespace backstep::fmi
