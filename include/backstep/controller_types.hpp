// The sizes and vector types that a class wrapping a controller (a sampled or filtered
// controller, a closed loop, a linearization, a Lyapunov function) takes over from it, declared
// by one macro, as Eigen's EIGEN_DENSE_PUBLIC_INTERFACE declares an expression's. A macro, not a
// base class: members of a dependent base are not found by unqualified lookup in a template, so
// each wrapper would have to name them again.
#pragma once

/// Declares in the class the sizes of x, Θ and ϱ (`n`, `q`, `r`) and `StateVector`,
/// `ThetaVector`, `RhoVector` as those of `Controller` (the interface of
/// TuningFunctionController), a dependent type. Write a ';' after it.
#define BACKSTEP_CONTROLLER_TYPES(Controller)             \
  static constexpr int n = Controller::n;                 \
  static constexpr int q = Controller::q;                 \
  static constexpr int r = Controller::r;                 \
  using StateVector = typename Controller::StateVector;   \
  using ThetaVector = typename Controller::ThetaVector;   \
  using RhoVector = typename Controller::RhoVector
