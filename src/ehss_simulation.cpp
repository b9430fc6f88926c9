// The EHSS scenario runner: scenario → (plant, model, gains, reference) → closed loop → CVODE
// → trace rows.
#include "backstep/sim/ehss_simulation.hpp"

#include <chrono>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/lyapunov.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/closed_loop.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::sim {
namespace {

using ehss::ControllerModel;
using GenericController = TuningFunctionController<ControllerModel, AnyReference>;

EhssScenario make_defaults(EhssCase reference_case) {
  EhssScenario s;
  s.reference_case = reference_case;
  s.simulation.duration_s = reference_case == EhssCase::step ? 2.0 : 10.0;
  s.simulation.output_step_s = 1e-3;
  s.simulation.cvode.relative_tolerance = 1e-8;
  s.simulation.cvode.absolute_tolerance = 1e-10;
  s.simulation.cvode.use_exact_jacobian = false;  // difference quotients (see README)
  return s;
}

void validate(const EhssScenario& s) {
  for (std::size_t i = 0; i < s.c.size(); ++i)
    if (!(s.c[i] > 0.0) || !std::isfinite(s.c[i]))
      throw std::invalid_argument("gain c" + std::to_string(i + 1) + " must be positive and finite");
  if (!(s.gamma >= 0.0) || !std::isfinite(s.gamma))
    throw std::invalid_argument("gamma must be >= 0 and finite");
  s.plant_parameters.validate();
  s.controller_nominal.validate();
  s.simulation.validate();
}

// Per-unit reference for the controller (positions divided by L).
AnyReference model_reference(EhssCase reference_case, double length_m) {
  if (reference_case == EhssCase::step)
    return FilteredStepReference(kStepHeight_m / length_m, kStepPrefilterBandwidth_rad_s,
                                 kStepPrefilterOrder);
  return SineReference{kSineAmplitude_m / length_m, kSineFrequency_rad_s, 0.0, 0.0};
}

GenericController::Gains make_gains(const EhssScenario& s, const ControllerModel::Parameters& nominal) {
  GenericController::Gains gains;
  for (int i = 0; i < 5; ++i) gains.c(i) = s.c[i];
  // Normalized per parameter: each estimate adapts at a rate relative to its own magnitude.
  gains.Gamma = (s.gamma * nominal.extended_theta().cwiseAbs2()).asDiagonal();
  gains.gamma = s.gamma * nominal.rho().cwiseAbs2();
  return gains;
}

template <class Controller>
EhssRunResult run_with(const EhssScenario& s, const Controller& controller,
                       const ControllerModel& model, const GenericController& generic,
                       TraceSink& sink) {
  ehss::PlantOptions options = s.plant == EhssPlantKind::matched ? ehss::PlantOptions::matched()
                                                                 : ehss::PlantOptions::real();
  if (s.plant == EhssPlantKind::real) {
    options.spool_stroke_limit_m = s.spool_stroke_limit_m;
    options.viscous_friction_n_s_per_m = s.viscous_friction_n_s_per_m;
    options.coulomb_friction_n = s.coulomb_friction_n;
  }
  const ehss::Plant plant(s.plant_parameters, options);
  auto plant_field = [plant, model](const ControllerModel::State& x, double u_model) {
    const ehss::PhysicalState derivative =
        plant.derivative(model.to_physical(x), model.spool_command_m(u_model));
    return model.to_model(derivative);  // the coordinate change is linear
  };

  const ControllerModel::Parameters nominal = model.nominal_parameters();
  const ClosedLoop loop(controller, plant_field, nominal.extended_theta().cwiseAbs(),
                        nominal.rho().cwiseAbs());
  const auto y0 = loop.pack(model.to_model(ehss::PhysicalState::Zero()), nominal.extended_theta(),
                            nominal.rho());

  // V needs the true parameters (in the model's coordinates) and Γ positive definite.
  std::optional<LyapunovFunction<ControllerModel, AnyReference>> lyapunov;
  if (s.gamma > 0.0) lyapunov.emplace(generic, model.parameters_of(s.plant_parameters));

  const std::vector<std::string> columns = ehss_trace_columns();
  sink.header(columns);
  EhssRunResult result;
  std::vector<double> row(columns.size());
  double sum_squared_error = 0.0;
  typename Controller::Output out;
  const double length = model.scaling().length_m;

  auto write_row = [&](double t, const auto& y) {
    const auto state = loop.unpack(y);
    controller.evaluate(state.x, state.theta_hat, state.rho_hat, t, out);
    const ehss::PhysicalState x = model.to_physical(state.x);
    const double reference_m = controller.reference()(t) * length;
    const double error = x(0) - reference_m;
    const double V = lyapunov ? lyapunov->value_from_errors(out.z, state.theta_hat, state.rho_hat)
                              : 0.5 * out.z.squaredNorm();
    std::size_t k = 0;
    row[k++] = t;
    row[k++] = reference_m;
    for (int i = 0; i < 5; ++i) row[k++] = x(i);
    row[k++] = model.spool_command_m(out.u);
    row[k++] = error;
    for (int i = 0; i < 5; ++i) row[k++] = out.z(i);
    row[k++] = V;
    row[k++] = state.dissipation_integral;
    for (int j = 0; j < Controller::q; ++j) row[k++] = state.theta_hat(j);
    for (int j = 0; j < Controller::r; ++j) row[k++] = state.rho_hat(j);
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (!std::isfinite(row[i])) {
        std::ostringstream message;
        message << "non-finite " << columns[i] << " at t = " << t << " s";
        throw std::runtime_error(message.str());
      }
    }
    sink.row(row);
    ++result.rows;
    sum_squared_error += error * error;
    result.max_abs_error_m = std::max(result.max_abs_error_m, std::abs(error));
    result.final_abs_error_m = std::abs(error);
    result.peak_abs_u_m = std::max(result.peak_abs_u_m, std::abs(row[7]));
    result.peak_abs_load_pressure_pa = std::max(result.peak_abs_load_pressure_pa, std::abs(x(2)));
  };

  const auto started = std::chrono::steady_clock::now();
  result.outcome = simulate(loop, y0, s.simulation, write_row);
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  result.rms_error_m = result.rows > 0 ? std::sqrt(sum_squared_error / result.rows) : 0.0;
  return result;
}

}  // namespace

EhssScenario EhssScenario::defaults(EhssCase reference_case) { return make_defaults(reference_case); }

std::vector<std::string> ehss_trace_columns() {
  return {"t",  "y_r", "x_L", "v_L", "P_L", "x_v", "v_v", "u", "e", "z1", "z2", "z3", "z4", "z5",
          "V",  "Q",   "theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat", "theta5_hat",
          "theta6_hat", "b2_hat", "b3_hat", "rho2_hat", "rho3_hat", "rho5_hat"};
}

EhssRunResult run_ehss_simulation(const EhssScenario& s, TraceSink& sink) {
  validate(s);
  const ControllerModel model(s.controller_nominal, ehss::Scaling{});
  const AnyReference reference = model_reference(s.reference_case, model.scaling().length_m);
  const GenericController::Gains gains = make_gains(s, model.nominal_parameters());
  const GenericController generic(model, reference, gains);
  if (s.controller == ControllerPath::dual_numbers)
    return run_with(s, generic, model, generic, sink);
  const ehss::FastController fast(model, reference, gains);
  return run_with(s, fast, model, generic, sink);
}

}  // namespace backstep::sim
