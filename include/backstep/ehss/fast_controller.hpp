// The EHSS tuning-function controller in closed form: the same law as
// TuningFunctionController<ControllerModel, AnyReference> (u, dΘ̂/dt, dϱ̂/dt, z), generated from
// ControllerModel itself by the generic generator (codegen/, tools/backstep_codegen/) into three
// laws, one per design's options (detail/*_generated.hpp; GeneratedCode.EhssLawIsUpToDate.*
// checks them against the generator):
//   TuningLaw         the plain law (thesis design),
//   RobustTuningLaw   with nonlinear damping and projection (robust design),
//   ModularLaw        with nonlinear damping, Γ = 0 and γ = 0 built in (modular design).
// The constructor takes the cheapest law that implements the gains. Γ must be diagonal (the
// per-parameter normalization the EHSS uses).
//
// The generated laws fold in the default model's constants (thesis nominal parameters,
// Scaling{}). A model with other nominal parameters or scaling is run by the dual-number path
// instead (same law, same interface; only slower).
#pragma once

#include <stdexcept>
#include <variant>

#include "backstep/codegen/generated_controller.hpp"
#include "backstep/ehss/detail/modular_law_generated.hpp"
#include "backstep/ehss/detail/robust_law_generated.hpp"
#include "backstep/ehss/detail/tuning_law_generated.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::ehss {

class FastController {
 public:
  using Generic = TuningFunctionController<ControllerModel, AnyReference>;
  using Generated = codegen::GeneratedController<detail::TuningLaw, ControllerModel, AnyReference>;
  using GeneratedRobust = codegen::GeneratedController<detail::RobustTuningLaw, ControllerModel, AnyReference>;
  using GeneratedModular = codegen::GeneratedController<detail::ModularLaw, ControllerModel, AnyReference>;
  using PlantDescription = ControllerModel;
  static constexpr int n = Generic::n;
  static constexpr int p = Generic::p;
  static constexpr int q = Generic::q;
  static constexpr int r = Generic::r;
  using StateVector = Generic::StateVector;
  using ThetaVector = Generic::ThetaVector;
  using RhoVector = Generic::RhoVector;
  using ThetaMatrix = Generic::ThetaMatrix;
  using Gains = Generic::Gains;
  using Output = Generic::Output;

  /// Which implementation evaluates the law.
  enum class Law { generic, plain, robust, modular };

  /// Throws std::invalid_argument for gains TuningFunctionController refuses and for a
  /// non-diagonal Γ.
  FastController(const ControllerModel& model, const AnyReference& reference, const Gains& gains)
      : law_(choose_law(model, reference, gains)) {}

  void evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                double t, Output& out) const {
    std::visit(
        [&](const auto& law) {
          law.plant().check_domain(x);
          law.evaluate(x, theta_hat, rho_hat, t, out);
        },
        law_);
  }
  Output evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                  double t) const {
    Output out;
    evaluate(x, theta_hat, rho_hat, t, out);
    return out;
  }

  /// The implementation in use: Law::generic when the model differs from the one the laws were
  /// generated for (the dual path runs).
  Law law() const { return static_cast<Law>(law_.index()); }
  bool uses_generated_law() const { return law() != Law::generic; }

  const ControllerModel& plant() const {
    return std::visit([](const auto& law) -> const ControllerModel& { return law.plant(); }, law_);
  }
  const AnyReference& reference() const {
    return std::visit([](const auto& law) -> const AnyReference& { return law.reference(); }, law_);
  }
  const Gains& gains() const {
    return std::visit([](const auto& law) -> const Gains& { return law.gains(); }, law_);
  }

 private:
  using Implementation = std::variant<Generic, Generated, GeneratedRobust, GeneratedModular>;  // in Law's order

  static Implementation choose_law(const ControllerModel& model, const AnyReference& reference, const Gains& gains) {
    const Generic generic(model, reference, gains);  // validates the gains
    if (!gains.Gamma.isDiagonal(0.0)) throw std::invalid_argument("ehss::FastController: Gamma must be diagonal");
    if (!codegen::plant_mismatch<detail::TuningLaw>(model).empty()) return generic;
    if (GeneratedModular::unsupported_gains(gains).empty()) return GeneratedModular(model, reference, gains);
    if (Generated::unsupported_gains(gains).empty()) return Generated(model, reference, gains);
    return GeneratedRobust(model, reference, gains);
  }

  Implementation law_;  // holds the model, the reference and the gains
};

}  // namespace backstep::ehss
