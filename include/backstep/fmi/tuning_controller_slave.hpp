// The FMI slave of a sampled tuning-function controller for any plant in the class, running the
// law generated for it (backstep_add_controller_fmu() in CMake builds the FMU from a plant
// header). At each communication point t_k it reads the measured state x (inputs) and, when an
// output is first asked for there or at the step, takes the sample: the command, the errors z
// and the estimates it outputs belong to t_k (direct feedthrough, as a drive computes within its
// sample). Its communication step is the sample period.
//
// Variables (FMI's structured names, entries from 1):
//   parameters  sample_period_s; c[i]; Gamma[j] (diagonal) or Gamma[j,l] (full) and gamma[k],
//               unless the law was generated without adaptation; kappa_w[i], kappa_theta[i],
//               kappa_x[i] if it has damping; Theta_min[j], Theta_max[j], rho_min[k], rho_max[k]
//               if it has projection; Theta_hat0[j], rho_hat0[k]; the reference: reference
//               ("constant", "sine", "step" or "inputs") and its reference_* values
//   inputs      x[i]; y_r, y_r_d1 .. y_r_d<n> (read only when reference = "inputs")
//   outputs     u, y_r_used, z[i], Theta_hat[j], rho_hat[k]
// i = 1..n (states), j = 1..q (Θ = [θ; b_k of the unknown coefficients but the last]), k = 1..r
// (ϱ_k = 1/b_k of the unknown coefficients).
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "backstep/codegen/generated_controller.hpp"
#include "backstep/fmi/slave.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::fmi {

namespace detail {

/// The reference of the controller slave, chosen by its parameters: y_r = offset + a shape
/// (none, a sine, a filtered step), or the host's y_r and its first N derivatives (inputs).
template <int N>
class SlaveReference {
 public:
  enum class Kind { constant, sine, step, inputs };
  using Jet = std::array<double, N + 1>;

  SlaveReference() = default;
  SlaveReference(Kind kind, double offset, AnyReference shape, const Jet* inputs)
      : kind_(kind), offset_(offset), shape_(std::move(shape)), inputs_(inputs) {}

  template <int K>
  std::array<double, K + 1> derivatives(double t) const {
    static_assert(K <= N, "SlaveReference: the host gives N derivatives of y_r");
    std::array<double, K + 1> out{};
    if (kind_ == Kind::inputs) {
      for (int k = 0; k <= K; ++k) out[k] = (*inputs_)[k];
      return out;
    }
    if (kind_ != Kind::constant) out = shape_.derivatives<K>(t);
    out[0] += offset_;
    return out;
  }

  static Kind parse(const std::string& text) {
    if (text == "constant") return Kind::constant;
    if (text == "sine") return Kind::sine;
    if (text == "step") return Kind::step;
    if (text == "inputs") return Kind::inputs;
    throw std::invalid_argument("must be constant, sine, step or inputs, got \"" + text + "\"");
  }

 private:
  Kind kind_ = Kind::constant;
  double offset_ = 0.0;
  AnyReference shape_;
  const Jet* inputs_ = nullptr;
};

inline std::string indexed(const std::string& name, int i) { return name + "[" + std::to_string(i + 1) + "]"; }

}  // namespace detail

/// The slave of the sampled controller of `Plant` on the generated law `Law`
/// (backstep/codegen/generated_controller.hpp), with its parameters at their defaults.
template <class Law, class Plant>
class TuningControllerSlave final : public Slave {
 public:
  using Reference = detail::SlaveReference<Plant::n>;
  using Controller = codegen::GeneratedController<Law, Plant, Reference>;
  using Sampled = sim::SampledTuningController<Controller>;
  using Structure = StrictFeedbackStructure<Plant>;
  BACKSTEP_CONTROLLER_TYPES(Controller);
  using Gains = typename Controller::Gains;
  static constexpr double kDefaultSamplePeriodS = 1e-3;

  explicit TuningControllerSlave(Plant plant) : plant_(std::move(plant)) {
    set_default_values();
    add_parameters();
    add_reference_parameters();
    for (int i = 0; i < n; ++i)
      add_real_input(detail::indexed("x", i), "measured state x_" + std::to_string(i + 1), &measured_(i));
    add_real_input("y_r", "the reference (reference = \"inputs\")", &reference_inputs_[0]);
    for (int k = 1; k <= n; ++k)
      add_real_input("y_r_d" + std::to_string(k),
                     "d^" + std::to_string(k) + " y_r / dt^" + std::to_string(k) + " (reference = \"inputs\")",
                     &reference_inputs_[static_cast<std::size_t>(k)]);
    add_outputs();
  }
  TuningControllerSlave(const TuningControllerSlave&) = delete;
  TuningControllerSlave& operator=(const TuningControllerSlave&) = delete;

  void initialize() override {
    check_bounds();
    const AnyReference shape = reference_kind_ == "step"
                                   ? AnyReference(FilteredStepReference(amplitude_, bandwidth_rad_s_,
                                                                        step_order_, start_s_))
                                   : AnyReference(SineReference{amplitude_, frequency_rad_s_, phase_rad_, 0.0});
    const Reference reference(Reference::parse(reference_kind_), offset_, shape, &reference_inputs_);
    sampled_.emplace(Controller(plant_, reference, gains_), theta_hat0_, rho_hat0_, sample_period_s_);
    points_.restart();
  }

  void step(double t, double h) override {
    check_sampled_step(t, h, points_.time_s(sample_period_s_), sample_period_s_, "sample_period_s");
    take_sample();
    points_.advance();
  }

 private:
  // The sample of this communication point, taken once.
  void take_sample() {
    if (!sampled_) return;
    points_.take_once([this] {
      const double t = points_.time_s(sample_period_s_);
      sampled_->sample(t, measured_);
      reference_used_ = sampled_->controller().reference().template derivatives<0>(t)[0];
    });
  }
  const Sampled* sampled() {
    take_sample();
    return sampled_ ? &*sampled_ : nullptr;
  }

  void set_default_values() {
    gains_.c.setOnes();
    const double adaptation = Law::kAdaptation ? 1.0 : 0.0;
    gains_.Gamma = adaptation * ThetaMatrix::Identity();
    gains_.gamma = RhoVector::Constant(adaptation);
    for (int i = 0; i < n; ++i)
      if (Structure::is_unknown(i)) rho_hat0_(Structure::kRhoIndex[i]) = Plant::coefficient_sign[i];
  }

  // A parameter at `value`, refused (naming the rule) unless finite and `allowed`.
  template <class Allowed>
  void add_parameter(std::string name, std::string description, double* value, Allowed allowed, std::string rule) {
    add_checked_real(std::move(name), std::move(description), Causality::parameter, value, allowed, std::move(rule));
  }
  void add_parameter(std::string name, std::string description, double* value) {
    add_finite_real(std::move(name), std::move(description), Causality::parameter, value);
  }
  // A bound: ±infinity is allowed (no bound), NaN is not.
  void add_bound(std::string name, std::string description, double* value) {
    add_real(std::move(name), std::move(description), Causality::parameter, [value] { return *value; },
             [value](double x) {
               if (std::isnan(x)) throw std::invalid_argument("must be a number or +-infinity");
               *value = x;
             });
  }

  static std::string theta_meaning(int j) {
    if (j < Structure::p) return "theta_" + std::to_string(j + 1);
    for (int i = 0; i < n; ++i)
      if (Structure::kBIndex[i] == j) return "b_" + std::to_string(i + 1);
    return "?";
  }
  static std::string rho_meaning(int k) {
    for (int i = 0; i < n; ++i)
      if (Structure::kRhoIndex[i] == k) return "1/b_" + std::to_string(i + 1);
    return "?";
  }

  void add_parameters() {
    const auto positive = [](double x) { return x > 0.0; };
    const auto non_negative = [](double x) { return x >= 0.0; };
    add_parameter("sample_period_s", "the sample period (s): the communication step", &sample_period_s_, positive,
                  "positive and finite");
    for (int i = 0; i < n; ++i)
      add_parameter(detail::indexed("c", i), "gain c_" + std::to_string(i + 1) + " of z_" + std::to_string(i + 1),
                    &gains_.c(i), positive, "positive and finite");
    if constexpr (Law::kAdaptation) {
      for (int j = 0; j < q; ++j) {
        if constexpr (Law::kFullGamma) {
          for (int l = 0; l < q; ++l)
            add_parameter("Gamma[" + std::to_string(j + 1) + "," + std::to_string(l + 1) + "]",
                          "adaptation gain matrix (symmetric, positive definite or zero)", &gains_.Gamma(j, l));
        } else {
          add_parameter(detail::indexed("Gamma", j), "adaptation gain of " + theta_meaning(j), &gains_.Gamma(j, j),
                        non_negative, "non-negative and finite");
        }
      }
      for (int k = 0; k < r; ++k)
        add_parameter(detail::indexed("gamma", k), "adaptation gain of " + rho_meaning(k), &gains_.gamma(k),
                      non_negative, "non-negative and finite");
    }
    if constexpr (Law::kDamping) {
      const std::pair<const char*, StateVector*> damping[] = {
          {"kappa_w", &gains_.kappa_w}, {"kappa_theta", &gains_.kappa_theta}, {"kappa_x", &gains_.kappa_x}};
      for (const auto& [name, gains] : damping)
        for (int i = 0; i < n; ++i)
          add_parameter(detail::indexed(name, i), std::string("nonlinear damping gain ") + name + " of step " +
                                                      std::to_string(i + 1),
                        &(*gains)(i), non_negative, "non-negative and finite");
    }
    if constexpr (Law::kProjection) {
      for (int j = 0; j < q; ++j) {
        add_bound(detail::indexed("Theta_min", j), "lower bound of the estimate of " + theta_meaning(j),
                  &gains_.bounds.theta_min(j));
        add_bound(detail::indexed("Theta_max", j), "upper bound of the estimate of " + theta_meaning(j),
                  &gains_.bounds.theta_max(j));
      }
      for (int k = 0; k < r; ++k) {
        add_bound(detail::indexed("rho_min", k), "lower bound of the estimate of " + rho_meaning(k),
                  &gains_.bounds.rho_min(k));
        add_bound(detail::indexed("rho_max", k), "upper bound of the estimate of " + rho_meaning(k),
                  &gains_.bounds.rho_max(k));
      }
    }
    for (int j = 0; j < q; ++j)
      add_parameter(detail::indexed("Theta_hat0", j), "initial estimate of " + theta_meaning(j), &theta_hat0_(j));
    for (int k = 0; k < r; ++k) {
      int step = 0;
      while (Structure::kRhoIndex[step] != k) ++step;
      const int sign = Plant::coefficient_sign[step];
      add_parameter(detail::indexed("rho_hat0", k), "initial estimate of " + rho_meaning(k) + " (of its known sign)",
                    &rho_hat0_(k), [sign](double x) { return sign * x > 0.0; },
                    std::string(sign > 0 ? "positive" : "negative") + " (the sign of b_" + std::to_string(step + 1) + ")");
    }
  }

  void add_reference_parameters() {
    Variable kind;
    kind.name = "reference";
    kind.description = "the reference: constant (y_r = reference_offset), sine, step (filtered), or inputs (y_r "
                       "and its derivatives from the host)";
    kind.type = VariableType::string;
    kind.get_string = [this] { return reference_kind_; };
    kind.set_string = [this](const std::string& text) {
      (void)Reference::parse(text);
      reference_kind_ = text;
    };
    variables_.push_back(std::move(kind));
    const auto positive = [](double x) { return x > 0.0; };
    add_parameter("reference_offset", "y_r = reference_offset + the shape", &offset_);
    add_parameter("reference_amplitude", "the sine's amplitude, the step's height", &amplitude_);
    add_parameter("reference_frequency_rad_s", "the sine's frequency (rad/s)", &frequency_rad_s_);
    add_parameter("reference_phase_rad", "the sine's phase (rad)", &phase_rad_);
    add_parameter("reference_bandwidth_rad_s", "the step prefilter's pole (rad/s)", &bandwidth_rad_s_, positive,
                  "positive and finite");
    add_parameter("reference_start_s", "the step's time (s)", &start_s_);
    Variable order;
    order.name = "reference_order";
    order.description = "the step prefilter's order m (poles at -reference_bandwidth_rad_s; m > n keeps y_r^(n) "
                        "continuous)";
    order.type = VariableType::integer;
    order.integer_min = n + 1;
    order.integer_max = FilteredStepReference::kMaxOrder;
    order.get_integer = [this] { return step_order_; };
    order.set_integer = [this](int m) {
      if (m < n + 1 || m > FilteredStepReference::kMaxOrder)
        throw std::invalid_argument("must be in [" + std::to_string(n + 1) + ", " +
                                    std::to_string(FilteredStepReference::kMaxOrder) + "], got " + std::to_string(m));
      step_order_ = m;
    };
    variables_.push_back(std::move(order));
  }

  void add_outputs() {
    add_real_output("u", "the control input of this sample, held until the next", [this] {
      const Sampled* s = sampled();
      return s ? s->last_output().u : 0.0;
    });
    add_real_output("y_r_used", "the reference the sample used", [this] { return sampled() ? reference_used_ : 0.0; });
    for (int i = 0; i < n; ++i)
      add_real_output(detail::indexed("z", i), "error coordinate z_" + std::to_string(i + 1) + " at the sample",
                      [this, i] {
                        const Sampled* s = sampled();
                        return s ? s->last_output().z(i) : 0.0;
                      });
    for (int j = 0; j < q; ++j)
      add_real_output(detail::indexed("Theta_hat", j), "the estimate of " + theta_meaning(j) + " at the sample",
                      [this, j] {
                        const Sampled* s = sampled();
                        return s ? s->theta_hat()(j) : theta_hat0_(j);
                      });
    for (int k = 0; k < r; ++k)
      add_real_output(detail::indexed("rho_hat", k), "the estimate of " + rho_meaning(k) + " at the sample",
                      [this, k] {
                        const Sampled* s = sampled();
                        return s ? s->rho_hat()(k) : rho_hat0_(k);
                      });
  }

  // The bounds as FMU parameters name them; the controller's own check stays the backstop.
  void check_bounds() const {
    if constexpr (Law::kProjection) {
      const auto& b = gains_.bounds;
      for (int j = 0; j < q; ++j)
        if (b.theta_min(j) > b.theta_max(j))
          throw std::invalid_argument(detail::indexed("Theta_min", j) + " exceeds " + detail::indexed("Theta_max", j));
      for (int k = 0; k < r; ++k)
        if (b.rho_min(k) > b.rho_max(k))
          throw std::invalid_argument(detail::indexed("rho_min", k) + " exceeds " + detail::indexed("rho_max", k));
    }
  }

  using ThetaMatrix = typename Controller::ThetaMatrix;

  Plant plant_;
  Gains gains_;
  ThetaVector theta_hat0_ = ThetaVector::Zero();
  RhoVector rho_hat0_ = RhoVector::Zero();
  double sample_period_s_ = kDefaultSamplePeriodS;
  std::string reference_kind_ = "sine";
  double offset_ = 0.0, amplitude_ = 1.0, frequency_rad_s_ = 1.0, phase_rad_ = 0.0;
  double bandwidth_rad_s_ = 10.0, start_s_ = 0.0;
  int step_order_ = n + 1;
  typename Reference::Jet reference_inputs_{};
  StateVector measured_ = StateVector::Zero();
  std::optional<Sampled> sampled_;
  CommunicationPoints points_;
  double reference_used_ = 0.0;
};

}  // namespace backstep::fmi

/// Defines the FMU's model_info() and make_slave() (backstep/fmi/slave.hpp) for the controller
/// of the plant `plant_instance` (an expression) on the generated law `Law`; the default step is
/// the default sample period.
#define BACKSTEP_TUNING_CONTROLLER_FMU(Law, Plant, plant_instance, identifier, description)              \
  namespace backstep::fmi {                                                                           \
  const ModelInfo& model_info() {                                                                     \
    static const ModelInfo info{identifier, description,                                              \
                                TuningControllerSlave<Law, Plant>::kDefaultSamplePeriodS};            \
    return info;                                                                                      \
  }                                                                                                   \
  std::unique_ptr<Slave> make_slave() {                                                               \
    return std::make_unique<TuningControllerSlave<Law, Plant>>(plant_instance);                        \
  }                                                                                                   \
  }
