// The tuning-function law of TuningFunctionController (docs/control-law.md), derived
// symbolically: the plant's β_i and φ_i are traced on Expr, and the recursion runs on the
// expression DAG with the partial derivatives ∂α_{K-1}/∂v taken on the DAG itself, all of them
// by one reverse sweep per level (Graph::gradient), so the sharing, the folding and the plant's
// zeros carry through all orders. The result is the DAG of u, dΘ̂/dt, dϱ̂/dt and z as functions
// of the inputs
//     x (n), Θ̂ (q), ϱ̂ (r), y_r..y_r^(n) (n+1), c (n), Γ (q diagonal or q×q), γ (r),
//     [κ_w, κ_θ, κ_x (n each)], [Θ̂ and ϱ̂ bounds: min, max (q, q, r, r)]
// with the options of the generic controller (docs/projection-and-damping.md) where
// LawOptions asks for them: nonlinear damping is a term of ᾱ_i that later levels differentiate;
// Yao's projection switches at run time (Op::outward), of dϱ̂_k/dt inside the recursion and of
// dΘ̂/dt on the output, exactly as TuningFunctionController does.
#pragma once

#include <array>
#include <stdexcept>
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
  /// Nonlinear damping: κ_w, κ_θ, κ_x (n each) are inputs, and ᾱ_i −= d_i z_i.
  bool damping = false;
  /// Yao's projection onto box bounds of Θ̂ and ϱ̂ (inputs theta_min, theta_max, rho_min,
  /// rho_max; ±∞ = none).
  bool projection = false;
  /// False: the law of the modular design, Γ = 0 and γ = 0 built in (the estimates are
  /// parameters; the rates are 0 and the terms that compensate them vanish from the law).
  bool adaptation = true;
  /// The state at which comparisons in the plant are decided (empty: x = 0).
  std::vector<double> trace_state;
};

/// The outputs of the law as nodes of the graph it was derived in.
struct LawExpressions {
  int n = 0, p = 0, q = 0, r = 0;
  bool full_gamma = false;
  bool damping = false;
  bool projection = false;
  bool adaptation = true;
  int u = Graph::kZero;
  std::vector<int> theta_hat_dot, rho_hat_dot, z;
};

/// The rate of an estimate after Yao's projection: 0 where it is at or past a bound and the
/// rate points outward (project_rate of projection.hpp), decided at run time.
inline Expr projected_rate(const Expr& estimate, const Expr& lower, const Expr& upper, const Expr& rate) {
  return rate * (Expr(1.0) - outward(estimate - upper, rate) - outward(lower - estimate, -rate));
}

namespace detail {

// The recursion of TuningFunctionController::evaluate_level on the DAG, one method per part.
template <class Plant>
class TuningLawDerivation {
  using Structure = StrictFeedbackStructure<Plant>;
  static constexpr int n = Structure::n, p = Structure::p, q = Structure::q, r = Structure::r;

 public:
  TuningLawDerivation(Graph& g, const Plant& plant, const LawOptions& options)
      : g_(g), plant_(plant), options_(options) {
    if (!options.trace_state.empty() && options.trace_state.size() != static_cast<std::size_t>(n))
      throw std::invalid_argument("derive_tuning_law: the trace state has " +
                                  std::to_string(options.trace_state.size()) + " entries; the plant has n = " +
                                  std::to_string(n));
    if (options.projection && !options.adaptation)
      throw std::invalid_argument("derive_tuning_law: projection needs adaptation (a law without it has no rates)");
    make_inputs();
  }

  LawExpressions derive() {
    for (int K = 1; K <= n; ++K) level(K);
    LawExpressions law;
    law.n = n;
    law.p = p;
    law.q = q;
    law.r = r;
    law.full_gamma = options_.full_gamma;
    law.damping = options_.damping;
    law.projection = options_.projection;
    law.adaptation = options_.adaptation;
    law.u = alpha_.id;
    for (int j = 0; j < q; ++j) {
      Expr rate = gamma_times(tau_, j);
      if (options_.projection) rate = projected_rate(theta_hat_[j], theta_min_[j], theta_max_[j], rate);
      law.theta_hat_dot.push_back(rate.id);
    }
    for (int k = 0; k < r; ++k) law.rho_hat_dot.push_back(rho_dot_[k].id);
    for (int i = 0; i < n; ++i) law.z.push_back(z_[i].id);
    return law;
  }

 private:
  static std::string name(const char* array, int index) { return std::string(array) + "[" + std::to_string(index) + "]"; }
  Expr input(const char* array, int index, double trace) { return Expr::node(g_.input(name(array, index), trace)); }

  // Inputs in the order x, Θ̂, ϱ̂, y_r, c, Γ, γ, κ_w, κ_θ, κ_x, bounds.
  void make_inputs() {
    const std::vector<double>& trace = options_.trace_state;
    for (int i = 0; i < n; ++i) x_[i] = input("x", i, trace.empty() ? 0.0 : trace[i]);
    for (int j = 0; j < q; ++j) theta_hat_[j] = input("theta_hat", j, 0.0);
    for (int i = 0; i < n; ++i)
      if (const int k = Structure::kRhoIndex[i]; k >= 0) rho_hat_[k] = input("rho_hat", k, Plant::coefficient_sign[i]);
    for (int k = 0; k <= n; ++k) yr_[k] = input("yr", k, 0.0);
    for (int i = 0; i < n; ++i) c_[i] = input("c", i, 1.0);
    // Γ_jl for j ≤ l (symmetric); a diagonal law has only Γ_jj; without adaptation Γ = 0, γ = 0.
    gamma_entries_.assign(static_cast<std::size_t>(q * q), Expr(0.0));
    for (int j = 0; j < q && options_.adaptation; ++j) {
      if (options_.full_gamma) {
        for (int l = j; l < q; ++l)
          gamma_entries_[j * q + l] = gamma_entries_[l * q + j] = input("Gamma", j * q + l, j == l ? 1.0 : 0.0);
      } else {
        gamma_entries_[j * q + j] = input("Gamma", j, 1.0);
      }
    }
    for (int k = 0; k < r; ++k) gamma_[k] = options_.adaptation ? input("gamma", k, 1.0) : Expr(0.0);
    if (options_.damping) {
      for (int i = 0; i < n; ++i) kappa_w_[i] = input("kappa_w", i, 0.0);
      for (int i = 0; i < n; ++i) kappa_theta_[i] = input("kappa_theta", i, 0.0);
      for (int i = 0; i < n; ++i) kappa_x_[i] = input("kappa_x", i, 0.0);
    }
    if (options_.projection) {
      for (int j = 0; j < q; ++j) theta_min_[j] = input("theta_min", j, -1.0);
      for (int j = 0; j < q; ++j) theta_max_[j] = input("theta_max", j, 1.0);
      for (int k = 0; k < r; ++k) rho_min_[k] = input("rho_min", k, -1.0);
      for (int k = 0; k < r; ++k) rho_max_[k] = input("rho_max", k, 1.0);
    }
    // Differentiation variables: x, Θ̂, ϱ̂ and t, through y_r..y_r^(n-1).
    for (const Expr& e : x_) wrt_.push_back(e.id);
    for (const Expr& e : theta_hat_) wrt_.push_back(e.id);
    for (const Expr& e : rho_hat_) wrt_.push_back(e.id);
    for (int k = 0; k < n; ++k) wrt_.push_back(yr_[k].id);
    alpha_ = yr_[0];  // α_0
  }

  const Expr& Gamma(int j, int l) const { return gamma_entries_[j * q + l]; }
  // (Γ v)_j
  Expr gamma_times(const std::array<Expr, q>& v, int j) const {
    Expr sum(0.0);
    for (int l = 0; l < q; ++l) sum += Gamma(j, l) * v[l];
    return sum;
  }
  // aᵀ Γ b
  Expr gamma_form(const std::array<Expr, q>& a, const std::array<Expr, q>& b) const {
    Expr sum(0.0);
    for (int j = 0; j < q; ++j) sum += a[j] * gamma_times(b, j);
    return sum;
  }

  // All partials of a by one reverse sweep; ∂a/∂t = Σ_k ∂a/∂y_r^(k) y_r^(k+1).
  struct Partials {
    std::array<Expr, n> x;
    std::array<Expr, q> theta;
    std::array<Expr, r> rho;
    Expr t;
  };
  Partials partials_of(const Expr& a) {
    const std::vector<int> gradient = g_.gradient(a.id, wrt_);
    Partials out;
    int m = 0;
    for (int i = 0; i < n; ++i) out.x[i] = Expr::node(gradient[m++]);
    for (int j = 0; j < q; ++j) out.theta[j] = Expr::node(gradient[m++]);
    for (int k = 0; k < r; ++k) out.rho[k] = Expr::node(gradient[m++]);
    out.t = Expr(0.0);
    for (int k = 0; k < n; ++k) out.t += Expr::node(gradient[m++]) * yr_[k + 1];
    return out;
  }

  // Level K: z_K, w_K, ζ_K, τ_K, ᾱ_K, α_K from α_{K-1} (alpha_, α_0 = y_r).
  void level(int K) {
    const int i = K - 1;
    z_[i] = x_[i] - alpha_;
    std::array<Expr, q> w{};
    const std::array<Expr, p> phi = plant_.phi(i, x_);
    for (int j = 0; j < p; ++j) w[j] = phi[j];
    const Partials da = partials_of(alpha_);
    Expr alpha_bar = add_regressor_and_minus_zeta(i, da, w);
    for (int j = 0; j < q; ++j) tau_[j] += w[j] * z_[i];
    alpha_bar -= c_[i] * z_[i];
    if (options_.damping) alpha_bar -= damping(i, da, w) * z_[i];
    for (int j = 0; j < q; ++j) alpha_bar -= w[j] * theta_hat_[j];
    // (∂a/∂Θ̂) Γ τ_K + (Σ z_k ∂α_{k-1}/∂Θ̂) Γ w_K
    for (int j = 0; j < q; ++j) {
      const Expr gamma_tau = gamma_times(tau_, j);
      const Expr gamma_w = gamma_times(w, j);
      alpha_bar += da.theta[j] * gamma_tau + z_dalpha_dtheta_[j] * gamma_w;
    }
    const Expr beta = plant_.beta(i, x_);
    if (Structure::is_unknown(i)) {
      const int k = Structure::kRhoIndex[i];
      alpha_ = rho_hat_[k] * alpha_bar / beta;
      rho_dot_[k] = (-double(Plant::coefficient_sign[i]) * gamma_[k]) * (alpha_bar * z_[i]);
      // Projected here, so that ζ of the levels above compensates the rate ϱ̂_K really has.
      if (options_.projection) rho_dot_[k] = projected_rate(rho_hat_[k], rho_min_[k], rho_max_[k], rho_dot_[k]);
    } else {
      alpha_ = alpha_bar / beta;
    }
    if (K >= 2)
      for (int j = 0; j < q; ++j) z_dalpha_dtheta_[j] += z_[i] * da.theta[j];
  }

  // w (= [φ_K; 0] on entry) −= Σ_{k<K} ∂a/∂x_k F_k [− β_{K-1} z_{K-1} e(b_{K-1})]; returns −ζ_K =
  // ∂a/∂t + Σ_{k<K} ∂a/∂x_k f_k + Σ_{k∈U,k<K} ∂a/∂ϱ̂_k ϱ̇_k [− β_{K-1} z_{K-1}].
  Expr add_regressor_and_minus_zeta(int i, const Partials& da, std::array<Expr, q>& w) const {
    Expr minus_zeta = da.t;
    for (int k = 0; k < i; ++k) {
      const Expr& dadx = da.x[k];
      const Expr beta_k = plant_.beta(k, x_);
      const Expr drive = beta_k * x_[k + 1];
      const std::array<Expr, p> phi_k = plant_.phi(k, x_);
      for (int j = 0; j < p; ++j) w[j] -= dadx * phi_k[j];
      if (const int b = Structure::kBIndex[k]; b >= 0) {
        w[b] -= dadx * drive;
      } else if (!Structure::is_unknown(k)) {
        minus_zeta += dadx * drive;
      }
      if (const int k_rho = Structure::kRhoIndex[k]; k_rho >= 0) minus_zeta += da.rho[k_rho] * rho_dot_[k_rho];
      if (k == i - 1) {
        if (const int b = Structure::kBIndex[i - 1]; b >= 0) {
          w[b] += beta_k * z_[i - 1];
        } else if (!Structure::is_unknown(i - 1)) {
          minus_zeta -= beta_k * z_[i - 1];
        }
      }
    }
    return minus_zeta;
  }

  // d_K = κ_w w_KᵀΓw_K + κ_θ (∂a/∂Θ̂)Γ(∂a/∂Θ̂)ᵀ + κ_x Σ_{k<K} (∂a/∂x_k)² (the last two from K = 2).
  Expr damping(int i, const Partials& da, const std::array<Expr, q>& w) const {
    Expr d = kappa_w_[i] * gamma_form(w, w);
    if (i == 0) return d;
    d += kappa_theta_[i] * gamma_form(da.theta, da.theta);
    Expr sum(0.0);
    for (int k = 0; k < i; ++k) sum += da.x[k] * da.x[k];
    return d + kappa_x_[i] * sum;
  }

  Graph& g_;
  const Plant& plant_;
  const LawOptions& options_;
  std::array<Expr, n> x_, c_, kappa_w_, kappa_theta_, kappa_x_;
  std::array<Expr, q> theta_hat_, theta_min_, theta_max_;
  std::array<Expr, r> rho_hat_, gamma_, rho_min_, rho_max_;
  std::array<Expr, n + 1> yr_;
  std::vector<Expr> gamma_entries_;
  std::vector<int> wrt_;
  // What the recursion carries from level to level.
  std::array<Expr, n> z_;
  std::array<Expr, q> tau_{};             // τ_K
  std::array<Expr, q> z_dalpha_dtheta_{}; // Σ_{k=2}^{K} z_k ∂α_{k-1}/∂Θ̂
  std::array<Expr, r> rho_dot_{};
  Expr alpha_;  // α_{K-1}
};

}  // namespace detail

/// Derives the tuning-function law of `plant` with `options` in graph g (which must be
/// current: Graph::Scope). Inputs are created in the order x, Θ̂, ϱ̂, y_r, c, Γ, γ, then the
/// options' (κ_w, κ_θ, κ_x; theta_min, theta_max, rho_min, rho_max).
template <class Plant>
LawExpressions derive_tuning_law(Graph& g, const Plant& plant, const LawOptions& options) {
  detail::TuningLawDerivation<Plant> derivation(g, plant, options);
  return derivation.derive();
}

}  // namespace backstep::codegen
