// The tuning-function law of TuningFunctionController (docs/control-law.md), derived
// symbolically: the plant's β_i and φ_i are traced on Expr, and the recursion runs on the
// expression DAG with the partial derivatives ∂α_{K-1}/∂v taken on the DAG itself, all of them
// by one reverse sweep per level (Graph::gradient), so the sharing, the folding and the plant's zeros carry through all
// orders. The result is the DAG of u, dΘ̂/dt, dϱ̂/dt and z as functions of the inputs
//     x (n), Θ̂ (q), ϱ̂ (r), y_r..y_r^(n) (n+1), c (n), Γ (q diagonal or q×q), γ (r).
// The plain law only: nonlinear damping and projection are options of the generic controller.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "backstep/codegen/expression.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::codegen {

/// How the law is generated.
struct LawOptions {
  /// Γ as a full symmetric q×q input (Gamma[j*q+l], read at l ≥ j) instead of its diagonal
  /// (Gamma[j]). A diagonal law needs q products per Γ-form instead of q².
  bool full_gamma = false;
  /// The state at which comparisons in the plant are decided (empty: x = 0).
  std::vector<double> trace_state;
};

/// The outputs of the law as nodes of the graph it was derived in.
struct LawExpressions {
  int n = 0, p = 0, q = 0, r = 0;
  bool full_gamma = false;
  int u = Graph::kZero;
  std::vector<int> theta_hat_dot, rho_hat_dot, z;
};

/// Derives the plain tuning-function law of `plant` in graph g (which must be current:
/// Graph::Scope). Inputs are created in the order x, Θ̂, ϱ̂, y_r, c, Γ, γ.
template <class Plant>
LawExpressions derive_tuning_law(Graph& g, const Plant& plant, const LawOptions& options) {
  using Structure = StrictFeedbackStructure<Plant>;
  constexpr int n = Structure::n, p = Structure::p, q = Structure::q, r = Structure::r;
  if (!options.trace_state.empty() && options.trace_state.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("derive_tuning_law: the trace state has " +
                                std::to_string(options.trace_state.size()) +
                                " entries; the plant has n = " + std::to_string(n));
  auto name = [](const char* array, int index) { return std::string(array) + "[" + std::to_string(index) + "]"; };

  // ---- inputs ----
  std::array<Expr, n> x;
  for (int i = 0; i < n; ++i)
    x[i] = Expr::node(g.input(name("x", i), options.trace_state.empty() ? 0.0 : options.trace_state[i]));
  std::array<Expr, q> theta_hat;
  for (int j = 0; j < q; ++j) theta_hat[j] = Expr::node(g.input(name("theta_hat", j), 0.0));
  std::array<Expr, r> rho_hat;
  for (int i = 0; i < n; ++i)
    if (Structure::kRhoIndex[i] >= 0)
      rho_hat[Structure::kRhoIndex[i]] =
          Expr::node(g.input(name("rho_hat", Structure::kRhoIndex[i]), Plant::coefficient_sign[i]));
  std::array<Expr, n + 1> yr;
  for (int k = 0; k <= n; ++k) yr[k] = Expr::node(g.input(name("yr", k), 0.0));
  std::array<Expr, n> c;
  for (int i = 0; i < n; ++i) c[i] = Expr::node(g.input(name("c", i), 1.0));
  // Γ_jl for j ≤ l (symmetric); a diagonal law has only Γ_jj.
  std::vector<Expr> gamma_entries(static_cast<std::size_t>(q * q), Expr(0.0));
  for (int j = 0; j < q; ++j) {
    if (options.full_gamma) {
      for (int l = j; l < q; ++l)
        gamma_entries[j * q + l] = gamma_entries[l * q + j] =
            Expr::node(g.input(name("Gamma", j * q + l), j == l ? 1.0 : 0.0));
    } else {
      gamma_entries[j * q + j] = Expr::node(g.input(name("Gamma", j), 1.0));
    }
  }
  auto Gamma = [&](int j, int l) -> const Expr& { return gamma_entries[j * q + l]; };
  std::array<Expr, r> gamma;
  for (int k = 0; k < r; ++k) gamma[k] = Expr::node(g.input(name("gamma", k), 1.0));

  // ---- differentiation variables: x, Θ̂, ϱ̂ and t, through y_r..y_r^(n-1) ----
  std::vector<int> wrt;
  for (const Expr& e : x) wrt.push_back(e.id);
  for (const Expr& e : theta_hat) wrt.push_back(e.id);
  for (const Expr& e : rho_hat) wrt.push_back(e.id);
  for (int k = 0; k < n; ++k) wrt.push_back(yr[k].id);
  // All partials of a by one reverse sweep; ∂a/∂t = Σ_k ∂a/∂y_r^(k) y_r^(k+1).
  struct Partials {
    std::array<Expr, n> x;
    std::array<Expr, q> theta;
    std::array<Expr, r> rho;
    Expr t;
  };
  auto partials_of = [&](const Expr& a) {
    const std::vector<int> gradient = g.gradient(a.id, wrt);
    Partials out;
    int m = 0;
    for (int i = 0; i < n; ++i) out.x[i] = Expr::node(gradient[m++]);
    for (int j = 0; j < q; ++j) out.theta[j] = Expr::node(gradient[m++]);
    for (int k = 0; k < r; ++k) out.rho[k] = Expr::node(gradient[m++]);
    out.t = Expr(0.0);
    for (int k = 0; k < n; ++k) out.t += Expr::node(gradient[m++]) * yr[k + 1];
    return out;
  };

  // ---- the recursion (TuningFunctionController::evaluate_level, plain law) ----
  std::array<Expr, n> z;
  std::array<Expr, q> tau{};             // τ_K
  std::array<Expr, q> z_dalpha_dtheta{}; // Σ_{k=2}^{K} z_k ∂α_{k-1}/∂Θ̂
  std::array<Expr, r> rho_dot{};
  Expr a = yr[0];  // α_0
  for (int K = 1; K <= n; ++K) {
    const int i = K - 1;
    z[i] = x[i] - a;
    std::array<Expr, q> w{};
    {
      const std::array<Expr, p> phi = plant.phi(i, x);
      for (int j = 0; j < p; ++j) w[j] = phi[j];
    }
    const Partials da = partials_of(a);
    Expr alpha_bar = da.t;  // -ζ_K accumulates here
    for (int k = 0; k < i; ++k) {
      const Expr& dadx = da.x[k];
      const Expr beta_k = plant.beta(k, x);
      const Expr drive = beta_k * x[k + 1];
      const std::array<Expr, p> phi_k = plant.phi(k, x);
      for (int j = 0; j < p; ++j) w[j] -= dadx * phi_k[j];
      if (const int b = Structure::kBIndex[k]; b >= 0) {
        w[b] -= dadx * drive;
      } else if (!Structure::is_unknown(k)) {
        alpha_bar += dadx * drive;
      }
      if (const int k_rho = Structure::kRhoIndex[k]; k_rho >= 0)
        alpha_bar += da.rho[k_rho] * rho_dot[k_rho];
      if (k == i - 1) {
        if (const int b = Structure::kBIndex[i - 1]; b >= 0) {
          w[b] += beta_k * z[i - 1];
        } else if (!Structure::is_unknown(i - 1)) {
          alpha_bar -= beta_k * z[i - 1];
        }
      }
    }
    for (int j = 0; j < q; ++j) tau[j] += w[j] * z[i];
    alpha_bar -= c[i] * z[i];
    for (int j = 0; j < q; ++j) alpha_bar -= w[j] * theta_hat[j];
    // (∂a/∂Θ̂) Γ τ_K + (Σ z_k ∂α_{k-1}/∂Θ̂) Γ w_K
    const std::array<Expr, q>& da_dtheta = da.theta;
    for (int j = 0; j < q; ++j) {
      Expr gamma_tau(0.0), gamma_w(0.0);
      for (int l = 0; l < q; ++l) {
        gamma_tau += Gamma(j, l) * tau[l];
        gamma_w += Gamma(j, l) * w[l];
      }
      alpha_bar += da_dtheta[j] * gamma_tau + z_dalpha_dtheta[j] * gamma_w;
    }
    const Expr beta = plant.beta(i, x);
    Expr alpha;
    if constexpr (r > 0) {
      if (Structure::is_unknown(i)) {
        const int k = Structure::kRhoIndex[i];
        alpha = rho_hat[k] * alpha_bar / beta;
        rho_dot[k] = (-double(Plant::coefficient_sign[i]) * gamma[k]) * (alpha_bar * z[i]);
      } else {
        alpha = alpha_bar / beta;
      }
    } else {
      alpha = alpha_bar / beta;
    }
    if (K >= 2)
      for (int j = 0; j < q; ++j) z_dalpha_dtheta[j] += z[i] * da_dtheta[j];
    a = alpha;
  }

  LawExpressions law;
  law.n = n;
  law.p = p;
  law.q = q;
  law.r = r;
  law.full_gamma = options.full_gamma;
  law.u = a.id;
  for (int j = 0; j < q; ++j) {
    Expr rate(0.0);
    for (int l = 0; l < q; ++l) rate += Gamma(j, l) * tau[l];
    law.theta_hat_dot.push_back(rate.id);
  }
  for (int k = 0; k < r; ++k) law.rho_hat_dot.push_back(rho_dot[k].id);
  for (int i = 0; i < n; ++i) law.z.push_back(z[i].id);
  return law;
}

}  // namespace backstep::codegen
