// The EHSS tuning-function controller in closed form: the same law as
// TuningFunctionController<ControllerModel, AnyReference> (u, dΘ̂/dt, dϱ̂/dt, z), generated from
// ControllerModel itself by the generic generator (codegen/, tools/backstep_codegen/) into
// detail/tuning_law_generated.hpp; GeneratedCode.EhssLawIsUpToDate checks that header against
// the generator. Γ must be diagonal (the per-parameter normalization the EHSS uses); damping and
// estimate bounds are refused, as the generated law is the plain one.
//
// The generated law folds in the default model's constants (thesis nominal parameters,
// Scaling{}). A model with other nominal parameters or scaling is run by the dual-number path
// instead (same law, same interface; only slower).
#pragma once

#include <optional>
#include <stdexcept>
#include <utility>

#include "backstep/codegen/generated_controller.hpp"
#include "backstep/ehss/detail/tuning_law_generated.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::ehss {

class FastController {
 public:
  using Generic = TuningFunctionController<ControllerModel, AnyReference>;
  using Generated = codegen::GeneratedController<detail::TuningLaw, ControllerModel, AnyReference>;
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

  FastController(ControllerModel model, AnyReference reference, const Gains& gains)
      : model_(std::move(model)), reference_(std::move(reference)), gains_(gains) {
    (void)Generic(model_, reference_, gains_);  // the generic constructor validates the gains
    if (!gains_.Gamma.isDiagonal(0.0))
      throw std::invalid_argument("ehss::FastController: Gamma must be diagonal");
    if (gains_.uses_damping() || gains_.uses_projection())
      throw std::invalid_argument(
          "ehss::FastController: nonlinear damping and estimate bounds need the generic controller "
          "(TuningFunctionController); the closed form implements the plain law");
    if (codegen::plant_mismatch<detail::TuningLaw>(model_).empty()) {
      generated_.emplace(model_, reference_, gains_);
    } else {
      generic_.emplace(model_, reference_, gains_);
    }
  }

  void evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                double t, Output& out) const {
    model_.check_domain(x);
    if (generated_) {
      generated_->evaluate(x, theta_hat, rho_hat, t, out);
    } else {
      generic_->evaluate(x, theta_hat, rho_hat, t, out);
    }
  }
  Output evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                  double t) const {
    Output out;
    evaluate(x, theta_hat, rho_hat, t, out);
    return out;
  }

  /// False when the model differs from the one the law was generated for (the dual path runs).
  bool uses_generated_law() const { return generated_.has_value(); }

  const ControllerModel& plant() const { return model_; }
  const AnyReference& reference() const { return reference_; }
  const Gains& gains() const { return gains_; }

 private:
  ControllerModel model_;
  AnyReference reference_;
  Gains gains_;
  std::optional<Generated> generated_;
  std::optional<Generic> generic_;
};

}  // namespace backstep::ehss
