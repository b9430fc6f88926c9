// The one list of an EhssScenario's fields (ehss_scenario_schema.hpp): each field's key, flag,
// help text with its unit, kind and rule, in the order a scenario file writes them. A new field
// is one line here (docs/architecture.md).
#include <array>
#include <climits>
#include <functional>
#include <string>
#include <utility>
#include <type_traits>
#include <vector>

#include "backstep/scenarios/ehss_scenario_schema.hpp"

namespace backstep::scenarios {
namespace {

template <class Enum>
EhssChoiceValue choice(Enum& member, std::vector<std::string> words) {
  return EhssChoiceValue{std::move(words), [&member] { return static_cast<int>(member); },
                         [&member](int index) { member = static_cast<Enum>(index); }};
}

template <class Int>
EhssIntegerValue integer(Int& member, long long lo, long long hi) {
  return EhssIntegerValue{[&member] { return static_cast<long long>(member); },
                          [&member](long long v) { member = static_cast<Int>(v); }, lo, hi,
                          std::is_unsigned_v<Int>};
}

EhssRealValue real(double& member, EhssRealRule rule = EhssRealRule::any) {
  return EhssRealValue{&member, 1, false, rule};
}

template <std::size_t N>
EhssRealValue reals(std::array<double, N>& values, EhssRealRule rule) {
  return EhssRealValue{values.data(), N, true, rule};
}

class FieldList {
 public:
  void add(std::string key, std::string flag, std::string help, EhssFieldValue value) {
    fields_.push_back(EhssField{std::move(key), std::move(flag), std::move(help), std::move(value)});
  }
  void add(std::string key, std::string help, EhssFieldValue value) {
    add(std::move(key), "", std::move(help), std::move(value));
  }
  std::vector<EhssField> take() { return std::move(fields_); }

 private:
  std::vector<EhssField> fields_;
};

// The physical parameters' own rules (PhysicalParameters::first_invalid) judge their values.
void add_physical_parameters(FieldList& f, const std::string& section, ehss::PhysicalParameters& p) {
  auto add = [&](const char* name, double& member, const char* help) { f.add(section + "." + name, help, real(member)); };
  add("ram_area_m2", p.ram_area_m2, "S, ram area (m^2)");
  add("total_volume_m3", p.total_volume_m3, "V_t, cylinder and hoses (m^3)");
  add("bulk_modulus_pa", p.bulk_modulus_pa, "beta_e, oil bulk modulus (Pa)");
  add("leakage_m3_per_s_pa", p.leakage_m3_per_s_pa, "C_tm, total leakage (m^3/s per Pa; >= 0)");
  add("flow_gain_m2_per_s_sqrt_pa", p.flow_gain_m2_per_s_sqrt_pa,
      "C = C_d w / sqrt(rho), valve flow gain (m^2/s per sqrt(Pa), x_v in m)");
  add("supply_pressure_pa", p.supply_pressure_pa, "P_s, supply pressure (Pa)");
  add("mass_kg", p.mass_kg, "m, actuator and load (kg)");
  add("valve_frequency_rad_s", p.valve_frequency_rad_s, "omega_e, valve natural frequency (rad/s)");
  add("valve_damping", p.valve_damping, "xi_e, valve damping ratio");
  add("friction_position_n_per_m2", p.friction_position_n_per_m2,
      "xi_1 of f_f = xi_1 x_L^2 + xi_2 v_L^2 (N/m^2; >= 0)");
  add("friction_velocity_n_s2_per_m2", p.friction_velocity_n_s2_per_m2, "xi_2 (N s^2/m^2; >= 0)");
}

void add_reference_and_plant(FieldList& f, EhssScenario& s) {
  f.add("reference.case", "case", "the reference: step (0.1 m through a 6th-order prefilter, 52.3 rad/s) or sine (0.1 sin(t) m)",
        choice(s.reference_case, {"step", "sine"}));
  f.add("plant.kind", "plant", "real: the thesis plant (sgn(x_v) orifice); matched: exactly the controller's model class",
        choice(s.plant, {"real", "matched"}));
  add_physical_parameters(f, "plant", s.plant_parameters);
  f.add("plant.spool_stroke_limit_m", "spool stroke limit of the real plant (m; 0 = none)",
        real(s.spool_stroke_limit_m, EhssRealRule::non_negative));
  f.add("plant.viscous_friction_n_s_per_m", "extra viscous friction B v_L of the real plant (N s/m; 0 = none)",
        real(s.viscous_friction_n_s_per_m, EhssRealRule::non_negative));
  f.add("plant.coulomb_friction_n", "extra Coulomb friction of the real plant (N; 0 = none)",
        real(s.coulomb_friction_n, EhssRealRule::non_negative));
  add_physical_parameters(f, "controller_nominal", s.controller_nominal);
}

void add_controller(FieldList& f, EhssScenario& s) {
  f.add("controller.kind", "tuning-functions: the adaptive backstepping law; pid: the PID baseline",
        choice(s.controller_kind, {"tuning-functions", "pid"}));
  f.add("controller.implementation", "controller",
        "closed-form (generated code, fast) or dual (the generic dual-number core): the same law",
        choice(s.controller_path, {"closed-form", "dual"}));
  f.add("controller.design", "design",
        "thesis: the thesis' normalized adaptation Gamma = gamma diag(Theta_nom^2) (works only as an ODE); "
        "robust: the [controller.robust] rates, projection, nonlinear damping, a Kalman filter when sampled; "
        "modular (sampled runs): the [controller.modular] least-squares identifier beside a law that treats "
        "the estimates as inputs",
        choice(s.design, {"thesis", "robust", "modular"}));
  f.add("controller.c", "gains", "gains c1..c5 (1/s)", reals(s.c, EhssRealRule::positive));
  f.add("controller.gamma", "gamma",
        "adaptation rate scale: Gamma = gamma diag(Theta_nom^2), gamma_k = gamma rho_k,nom^2; 0 = no adaptation",
        real(s.gamma));
  f.add("controller.estimates", "estimates",
        "the modular design's parameters: identified (its identifier) or true (the oracle baseline: the law "
        "reads the rig's true parameters, nothing adapts)",
        choice(s.estimates, {"identified", "true"}));
  f.add("controller.spool_command_limit_m", "spool-limit", "saturation of the spool command, +-M (m; 0 = none)",
        real(s.spool_command_limit_m, EhssRealRule::non_negative));
}

void add_tunings(FieldList& f, EhssScenario& s) {
  using R = EhssRealRule;
  EhssRobustTuning& r = s.robust;
  f.add("controller.robust.theta_rate", "Gamma_jj = gamma rate_j Theta_nom,j^2 (theta1..theta6, b2, b3)",
        reals(r.theta_rate, R::positive));
  f.add("controller.robust.rho_rate", "gamma_k = gamma rate_k rho_k,nom^2 (rho2, rho3, rho5)",
        reals(r.rho_rate, R::positive));
  f.add("controller.robust.kappa_w",
        "damping kappa_w,i z_i w_i' Gamma w_i: the parameter error (docs/projection-and-damping.md)",
        reals(r.kappa_w, R::non_negative));
  f.add("controller.robust.kappa_theta", "damping kappa_theta,i A_i Gamma A_i': errors in the applied estimate rates",
        reals(r.kappa_theta, R::non_negative));
  f.add("controller.robust.kappa_x", "damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2: unmodelled terms",
        reals(r.kappa_x, R::non_negative));
  f.add("controller.robust.box", "every estimate stays within [1/box, box] x its nominal value (>= 1)",
        real(r.box, R::at_least_one));
  f.add("controller.robust.process_noise", "Kalman filter model-error intensity per state (per-unit^2 per s)",
        reals(r.process_noise, R::non_negative));

  EhssModularTuning& m = s.modular;
  f.add("controller.modular.kappa_x", "damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2 of the law",
        reals(m.kappa_x, R::non_negative));
  f.add("controller.modular.filter_rate_rad_s", "lambda of the identifier's filters lambda/(s + lambda) (rad/s)",
        real(m.filter_rate_rad_s, R::positive));
  f.add("controller.modular.prior_sd", "prior standard deviation, fraction of each nominal parameter (x gamma)",
        real(m.prior_sd, R::non_negative));
  f.add("controller.modular.drift_per_s", "random-walk intensity, (fraction of nominal)^2 per s (x gamma^2)",
        real(m.drift_per_s, R::non_negative));
  f.add("controller.modular.equation_sd_factor", "equation error = factor x lambda x the sensor's sigma",
        real(m.equation_sd_factor, R::positive));
  f.add("controller.modular.box", "every estimate stays within [1/box, box] x its nominal value (>= 1)",
        real(m.box, R::at_least_one));
  f.add("controller.modular.saturation_margin",
        "a sample with the spool within this fraction of its stroke limit, or the command at its limit, is not "
        "used for identification (0 to below 1)",
        real(m.saturation_margin, R::fraction));
  f.add("controller.modular.state_filter",
        "the law reads the [controller.robust] Kalman filter's state (the identifier: the measurements)",
        EhssBooleanValue{&m.state_filter});

  PidGains& pid = s.pid;
  f.add("controller.pid.kp_m_per_m", "PID proportional gain (m of spool per m)", real(pid.kp_m_per_m, R::non_negative));
  f.add("controller.pid.ki_m_per_m_s", "PID integral gain (m of spool per m s)", real(pid.ki_m_per_m_s, R::non_negative));
  f.add("controller.pid.kd_m_s_per_m", "PID derivative gain (m s of spool per m)", real(pid.kd_m_s_per_m, R::non_negative));
  f.add("controller.pid.spool_limit_m", "PID command limit (m)", real(pid.spool_limit_m, R::positive));
}

void add_sampling(FieldList& f, EhssScenario& s) {
  using R = EhssRealRule;
  EhssSampling& p = s.sampling;
  f.add("sampling.sample_rate_hz", "sample-rate",
        "the controller sampled at this rate (Hz), zero-order hold, estimates updated at the samples; "
        "0 = continuous (the controller inside the ODE)",
        real(p.sample_rate_hz, R::non_negative));
  f.add("sampling.delay_samples", "delay-samples",
        "computation delay of a sampled run: u computed at t_k is applied from t_{k+D} (samples)",
        integer(p.delay_samples, 0, kMaxDelaySamples));
  f.add("sampling.noise", "noise",
        "sensor noise of a sampled run (sigma: x_L 1 um, v_L 1 mm/s, P_L 0.1 % of P_s, x_v 1 um, v_v 1 mm/s)",
        EhssBooleanValue{&p.noise});
  f.add("sampling.noise_scale", "noise-scale", "factor on the noise's sigma", real(p.noise_scale, R::non_negative));
  f.add("sampling.noise_channel_scale", "factor on each sensor's sigma (x_L, v_L, P_L, x_v, v_v); 0 = that sensor exact",
        reals(p.noise_channel_scale, R::non_negative));
  f.add("sampling.seed", "seed", "seed of the sensor noise (0 .. 2^63-1)",
        integer(p.seed, 0, static_cast<long long>(kMaxSeed)));
  f.add("sampling.sensors", "sensors",
        "the states a sampled controller reads (of x_L, v_L, P_L, x_v, v_v, or all); the Kalman filter "
        "estimates the rest",
        EhssSelectionValue{&ehss_sensor_names(), &p.sensors});
  f.add("sampling.position_resolution_m", "position-resolution",
        "resolution of the position sensor, an encoder's count (m; 0 = none)",
        real(p.position_resolution_m, R::non_negative));
  f.add("sampling.pressure_resolution_pa", "pressure-resolution",
        "resolution of the load pressure sensor, its ADC's count (Pa; 0 = none)",
        real(p.pressure_resolution_pa, R::non_negative));
  f.add("sampling.integrator", "integrator",
        "what integrates the rig between samples: arkode (ARKODE's one-step explicit Runge-Kutta method) or "
        "cvode (CVODE's BDF, restarted at every sample); tolerances: simulation.cvode",
        choice(p.integrator, {"arkode", "cvode"}));
}

void add_simulation(FieldList& f, EhssScenario& s) {
  using R = EhssRealRule;
  sim::SimulationOptions& o = s.simulation;
  f.add("simulation.duration_s", "duration", "simulated time (s)", real(o.duration_s, R::positive));
  f.add("simulation.output_step_s", "output-step", "output grid step (s)", real(o.output_step_s, R::positive));
  sim::CvodeOptions& c = o.cvode;
  f.add("simulation.cvode.relative_tolerance", "rtol", "relative tolerance of the integrators",
        real(c.relative_tolerance, R::positive));
  f.add("simulation.cvode.absolute_tolerance", "atol", "absolute tolerance of the integrators (per-unit states)",
        real(c.absolute_tolerance, R::positive));
  f.add("simulation.cvode.max_steps_per_output", "max-steps", "integrator step limit between two output times",
        integer(c.max_steps_per_output, 1, LONG_MAX));
  f.add("simulation.cvode.max_step_size", "largest step (s; 0 = no limit)", real(c.max_step_size, R::non_negative));
  f.add("simulation.cvode.initial_step_size", "first step (s; 0 = CVODE's estimate)",
        real(c.initial_step_size, R::non_negative));
  f.add("simulation.cvode.max_order", "BDF order, 1..5", integer(c.max_order, 1, 5));
  f.add("simulation.cvode.use_exact_jacobian", "false: difference-quotient Jacobian",
        EhssBooleanValue{&c.use_exact_jacobian});
}

}  // namespace

std::vector<EhssField> ehss_scenario_fields(EhssScenario& scenario) {
  FieldList fields;
  add_reference_and_plant(fields, scenario);
  add_controller(fields, scenario);
  add_tunings(fields, scenario);
  add_sampling(fields, scenario);
  add_simulation(fields, scenario);
  return fields.take();
}

}  // namespace backstep::scenarios
