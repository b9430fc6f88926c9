// The one list of an EhssScenario's fields (ehss_scenario_schema.hpp): each field's key, flag,
// help text with its unit, kind and rule, in the order a scenario file writes them, one function
// per TOML table. A new field is one line in its table's function (docs/architecture.md).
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

// The fields of one TOML table, keyed as the scenario file writes them under its header: the
// table's name is written once, not in every key.
class Table {
 public:
  Table(std::vector<EhssField>& fields, const std::string& name) : fields_(fields), prefix_(name + ".") {}
  void add(const char* key, std::string flag, std::string help, EhssFieldValue value) {
    fields_.push_back(EhssField{prefix_ + key, std::move(flag), std::move(help), std::move(value)});
  }
  void add(const char* key, std::string help, EhssFieldValue value) {
    add(key, "", std::move(help), std::move(value));
  }

 private:
  std::vector<EhssField>& fields_;
  std::string prefix_;
};

using R = EhssRealRule;

// Keyed by the members' own names: the rules name a parameter PhysicalParameters::first_invalid
// refuses by its table and that name, so the macro writes each name once and the key cannot drift
// from its member. first_invalid, not a rule here, judges the values.
void add_physical_parameters(Table f, ehss::PhysicalParameters& p) {
#define BACKSTEP_PARAMETER(member, help) f.add(#member, help, real(p.member))
  BACKSTEP_PARAMETER(ram_area_m2, "S, ram area (m^2)");
  BACKSTEP_PARAMETER(total_volume_m3, "V_t, cylinder and hoses (m^3)");
  BACKSTEP_PARAMETER(bulk_modulus_pa, "beta_e, oil bulk modulus (Pa)");
  BACKSTEP_PARAMETER(leakage_m3_per_s_pa, "C_tm, total leakage (m^3/s per Pa; >= 0)");
  BACKSTEP_PARAMETER(flow_gain_m2_per_s_sqrt_pa,
                     "C = C_d w / sqrt(rho), valve flow gain (m^2/s per sqrt(Pa), x_v in m)");
  BACKSTEP_PARAMETER(supply_pressure_pa, "P_s, supply pressure (Pa)");
  BACKSTEP_PARAMETER(mass_kg, "m, actuator and load (kg)");
  BACKSTEP_PARAMETER(valve_frequency_rad_s, "omega_e, valve natural frequency (rad/s)");
  BACKSTEP_PARAMETER(valve_damping, "xi_e, valve damping ratio");
  BACKSTEP_PARAMETER(friction_position_n_per_m2, "xi_1 of f_f = xi_1 x_L^2 + xi_2 v_L^2 (N/m^2; >= 0)");
  BACKSTEP_PARAMETER(friction_velocity_n_s2_per_m2, "xi_2 (N s^2/m^2; >= 0)");
#undef BACKSTEP_PARAMETER
}

void add_reference(Table f, EhssScenario& s) {
  f.add("case", "case",
        "the reference: step (0.1 m through a 6th-order prefilter, 52.3 rad/s) or sine (A sin(omega t); the "
        "thesis' 0.1 sin(t) m by default)",
        choice(s.reference_case, {"step", "sine"}));
  f.add("sine_amplitude_m", "sine-amplitude", "A of the sine case (m; the step case takes only the default)",
        real(s.sine_amplitude_m, R::positive));
  f.add("sine_frequency_rad_s", "sine-frequency",
        "omega of the sine case (rad/s; the step case takes only the default); identifying the load's mass "
        "needs its inertia excited, e.g. 5 mm at 40 rad/s: docs/identification.md",
        real(s.sine_frequency_rad_s, R::positive));
}

void add_plant(Table f, EhssScenario& s) {
  f.add("kind", "plant", "real: the thesis plant (sgn(x_v) orifice); matched: exactly the controller's model class",
        choice(s.plant, {"real", "matched"}));
  add_physical_parameters(f, s.plant_parameters);
  // The real plant's departures from the thesis model: each >= 0, and 0 leaves it out.
  auto departure = [&f](const char* key, double& member, const char* help) {
    f.add(key, help, real(member, R::non_negative));
  };
  departure("spool_stroke_limit_m", s.spool_stroke_limit_m, "spool stroke limit of the real plant (m; 0 = none)");
  departure("viscous_friction_n_s_per_m", s.viscous_friction_n_s_per_m,
            "extra viscous friction B v_L of the real plant (N s/m; 0 = none)");
  departure("coulomb_friction_n", s.coulomb_friction_n, "extra Coulomb friction of the real plant (N; 0 = none)");
}

void add_controller(Table f, EhssScenario& s) {
  f.add("kind", "tuning-functions: the adaptive backstepping law; pid: the PID baseline",
        choice(s.controller_kind, {"tuning-functions", "pid"}));
  f.add("implementation", "controller",
        "closed-form (generated code, fast) or dual (the generic dual-number core): the same law",
        choice(s.controller_path, {"closed-form", "dual"}));
  f.add("design", "design",
        "thesis: the thesis' normalized adaptation Gamma = gamma diag(Theta_nom^2) (works only as an ODE); "
        "robust: the [controller.robust] rates, projection, nonlinear damping, a Kalman filter when sampled; "
        "modular (sampled runs): the [controller.modular] least-squares identifier beside a law that treats "
        "the estimates as inputs",
        choice(s.design, {"thesis", "robust", "modular"}));
  f.add("c", "gains", "gains c1..c5 (1/s)", reals(s.c, R::positive));
  f.add("gamma", "gamma",
        "adaptation rate scale: Gamma = gamma diag(Theta_nom^2), gamma_k = gamma rho_k,nom^2; 0 = no adaptation",
        real(s.gamma));
  f.add("estimates", "estimates",
        "the modular design's parameters: identified (its identifier) or true (the oracle baseline: the law "
        "reads the rig's true parameters, nothing adapts)",
        choice(s.estimates, {"identified", "true"}));
  f.add("spool_command_limit_m", "spool-limit", "saturation of the spool command, +-M (m; 0 = none)",
        real(s.spool_command_limit_m, R::non_negative));
}

// What both adaptive designs tune alike: the law's nonlinear damping kappa_x (`role`: what it is
// for in that design) and the bounds of the estimates (EstimateBounds).
void add_state_damping(Table& f, std::array<double, 5>& kappa_x, const char* role) {
  f.add("kappa_x", std::string("damping kappa_x,i sum_k (d alpha_{i-1}/d x_k)^2") + role,
        reals(kappa_x, R::non_negative));
}
void add_estimate_box(Table& f, double& box) {
  f.add("box", "every estimate stays within [1/box, box] x its nominal value (>= 1)", real(box, R::at_least_one));
}

void add_robust_tuning(Table f, EhssRobustTuning& r) {
  f.add("theta_rate", "Gamma_jj = gamma rate_j Theta_nom,j^2 (theta1..theta6, b2, b3)",
        reals(r.theta_rate, R::positive));
  f.add("rho_rate", "gamma_k = gamma rate_k rho_k,nom^2 (rho2, rho3, rho5)", reals(r.rho_rate, R::positive));
  f.add("kappa_w", "damping kappa_w,i z_i w_i' Gamma w_i: the parameter error (docs/projection-and-damping.md)",
        reals(r.kappa_w, R::non_negative));
  f.add("kappa_theta", "damping kappa_theta,i A_i Gamma A_i': errors in the applied estimate rates",
        reals(r.kappa_theta, R::non_negative));
  add_state_damping(f, r.kappa_x, ": unmodelled terms");
  add_estimate_box(f, r.box);
  f.add("process_noise", "Kalman filter model-error intensity per state (per-unit^2 per s)",
        reals(r.process_noise, R::non_negative));
}

void add_modular_tuning(Table f, EhssModularTuning& m) {
  add_state_damping(f, m.kappa_x, " of the law");
  f.add("filter_rate_rad_s", "lambda of the identifier's filters lambda/(s + lambda) (rad/s)",
        real(m.filter_rate_rad_s, R::positive));
  f.add("prior_sd", "prior standard deviation, fraction of each nominal parameter (x gamma)",
        real(m.prior_sd, R::non_negative));
  f.add("drift_per_s", "random-walk intensity, (fraction of nominal)^2 per s (x gamma^2)",
        real(m.drift_per_s, R::non_negative));
  f.add("equation_sd_factor", "equation error = factor x lambda x the sensor's sigma",
        real(m.equation_sd_factor, R::positive));
  add_estimate_box(f, m.box);
  f.add("saturation_margin",
        "a sample with the spool within this fraction of its stroke limit, or the command at its limit, is not "
        "used for identification (0 to below 1)",
        real(m.saturation_margin, R::fraction));
  f.add("state_filter", "the law reads the [controller.robust] Kalman filter's state (the identifier: the measurements)",
        EhssBooleanValue{&m.state_filter});
  f.add("identifier_reading", "identifier-reading",
        "what the identifier regresses on: shared (the reading the law uses) or separate (a second conversion of "
        "each sensor within the sample period, with noise of its own; docs/identification.md)",
        choice(m.identifier_reading, {"shared", "separate"}));
}

void add_pid_gains(Table f, PidGains& pid) {
  f.add("kp_m_per_m", "PID proportional gain (m of spool per m)", real(pid.kp_m_per_m, R::non_negative));
  f.add("ki_m_per_m_s", "PID integral gain (m of spool per m s)", real(pid.ki_m_per_m_s, R::non_negative));
  f.add("kd_m_s_per_m", "PID derivative gain (m s of spool per m)", real(pid.kd_m_s_per_m, R::non_negative));
  f.add("spool_limit_m", "PID command limit (m)", real(pid.spool_limit_m, R::positive));
}

void add_sampling(Table f, EhssSampling& p) {
  f.add("sample_rate_hz", "sample-rate",
        "the controller sampled at this rate (Hz), zero-order hold, estimates updated at the samples; "
        "0 = continuous (the controller inside the ODE)",
        real(p.sample_rate_hz, R::non_negative));
  f.add("delay_samples", "delay-samples",
        "computation delay of a sampled run: u computed at t_k is applied from t_{k+D} (samples)",
        integer(p.delay_samples, 0, kMaxDelaySamples));
  f.add("noise", "noise",
        "sensor noise of a sampled run (sigma: x_L 1 um, v_L 1 mm/s, P_L 0.1 % of P_s, x_v 1 um, v_v 1 mm/s)",
        EhssBooleanValue{&p.noise});
  f.add("noise_scale", "noise-scale", "factor on the noise's sigma", real(p.noise_scale, R::non_negative));
  f.add("noise_channel_scale", "factor on each sensor's sigma (x_L, v_L, P_L, x_v, v_v); 0 = that sensor exact",
        reals(p.noise_channel_scale, R::non_negative));
  f.add("seed", "seed", "seed of the sensor noise (0 .. 2^63-1)", integer(p.seed, 0, static_cast<long long>(kMaxSeed)));
  f.add("sensors", "sensors",
        "the states a sampled controller reads (of x_L, v_L, P_L, x_v, v_v, or all); the Kalman filter "
        "estimates the rest",
        EhssSelectionValue{&ehss_sensor_names(), &p.sensors});
  f.add("position_resolution_m", "position-resolution",
        "resolution of the position sensor, an encoder's count (m; 0 = none)",
        real(p.position_resolution_m, R::non_negative));
  f.add("pressure_resolution_pa", "pressure-resolution",
        "resolution of the load pressure sensor, its ADC's count (Pa; 0 = none)",
        real(p.pressure_resolution_pa, R::non_negative));
  f.add("integrator", "integrator",
        "what integrates the rig between samples: arkode (ARKODE's one-step explicit Runge-Kutta method) or "
        "cvode (CVODE's BDF, restarted at every sample); tolerances: simulation.cvode",
        choice(p.integrator, {"arkode", "cvode"}));
}

void add_simulation(Table f, sim::SimulationOptions& o) {
  f.add("duration_s", "duration", "simulated time (s)", real(o.duration_s, R::positive));
  f.add("output_step_s", "output-step", "output grid step (s)", real(o.output_step_s, R::positive));
}

void add_cvode(Table f, sim::CvodeOptions& c) {
  f.add("relative_tolerance", "rtol", "relative tolerance of the integrators", real(c.relative_tolerance, R::positive));
  f.add("absolute_tolerance", "atol", "absolute tolerance of the integrators (per-unit states)",
        real(c.absolute_tolerance, R::positive));
  f.add("max_steps_per_output", "max-steps", "integrator step limit between two output times",
        integer(c.max_steps_per_output, 1, LONG_MAX));
  f.add("max_step_size", "largest step (s; 0 = no limit)", real(c.max_step_size, R::non_negative));
  f.add("initial_step_size", "first step (s; 0 = CVODE's estimate)", real(c.initial_step_size, R::non_negative));
  f.add("max_order", "BDF order, 1..5", integer(c.max_order, 1, 5));
  f.add("use_exact_jacobian", "false: difference-quotient Jacobian", EhssBooleanValue{&c.use_exact_jacobian});
}

}  // namespace

std::vector<EhssField> ehss_scenario_fields(EhssScenario& scenario) {
  std::vector<EhssField> fields;
  add_reference(Table(fields, "reference"), scenario);
  add_plant(Table(fields, "plant"), scenario);
  add_physical_parameters(Table(fields, "controller_nominal"), scenario.controller_nominal);
  add_controller(Table(fields, "controller"), scenario);
  add_robust_tuning(Table(fields, "controller.robust"), scenario.robust);
  add_modular_tuning(Table(fields, "controller.modular"), scenario.modular);
  add_pid_gains(Table(fields, "controller.pid"), scenario.pid);
  add_sampling(Table(fields, "sampling"), scenario.sampling);
  add_simulation(Table(fields, "simulation"), scenario.simulation);
  add_cvode(Table(fields, "simulation.cvode"), scenario.simulation.cvode);
  return fields;
}

}  // namespace backstep::scenarios
