"""The tuning-function law (docs/control-law.md, plain law, diagonal Γ) on CasADi SX, for the
benchmarks' peers only: CasADi's own symbolic engine and its reverse-mode gradient, derived from
the spec independently of the C++ core, so the peer is a cross-check as well as a yardstick.

A plant is given as Python: n, p, coefficient_sign (0 known, ±1 unknown of that sign),
beta(i, x) and phi(i, x) (0-based steps, as in include/backstep/strict_feedback.hpp).
Inputs (the layout of the generated C++ law): x (n), theta_hat (q), rho_hat (r), yr (n+1),
c (n), Gamma (q, the diagonal), gamma (r); outputs u, theta_hat_dot, rho_hat_dot, z.
"""
import casadi as ca


def derive(n, p, coefficient_sign, beta, phi, x=None, extra_inputs=()):
    """Returns (inputs, outputs): dicts name -> list of SX scalars."""
    sym = ca.SX.sym
    unknown = [i for i in range(n) if coefficient_sign[i] != 0]
    rho_index = {i: k for k, i in enumerate(unknown)}
    b_index = {i: p + rho_index[i] for i in unknown if i < n - 1}
    q, r = p + len(b_index), len(unknown)
    x = [sym(f"x{i}") for i in range(n)] if x is None else x
    theta_hat = [sym(f"theta_hat{j}") for j in range(q)]
    rho_hat = [sym(f"rho_hat{k}") for k in range(r)]
    yr = [sym(f"yr{k}") for k in range(n + 1)]
    c = [sym(f"c{i}") for i in range(n)]
    Gamma = [sym(f"Gamma{j}") for j in range(q)]
    gamma = [sym(f"gamma{k}") for k in range(r)]
    variables = x + theta_hat + rho_hat + yr[:n]
    V = ca.vertcat(*variables)

    z, tau, zda, rho_dot = [], [0] * q, [0] * q, [0] * r
    a = yr[0]
    for K in range(1, n + 1):
        i = K - 1
        grad = ca.gradient(a, V) if isinstance(a, ca.SX) else ca.SX.zeros(V.shape[0])
        d_x = [grad[k] for k in range(n)]
        d_theta = [grad[n + j] for j in range(q)]
        d_rho = [grad[n + q + k] for k in range(r)]
        d_t = sum(grad[n + q + r + k] * yr[k + 1] for k in range(n))
        z.append(x[i] - a)
        w = list(phi(i, x)) + [0] * (q - p)
        alpha_bar = d_t
        for k in range(i):
            drive = beta(k, x) * x[k + 1]
            phi_k = phi(k, x)
            for j in range(p):
                w[j] = w[j] - d_x[k] * phi_k[j]
            if k in b_index:
                w[b_index[k]] = w[b_index[k]] - d_x[k] * drive
            elif k not in rho_index:
                alpha_bar = alpha_bar + d_x[k] * drive
            if k in rho_index:
                alpha_bar = alpha_bar + d_rho[rho_index[k]] * rho_dot[rho_index[k]]
            if k == i - 1:
                if k in b_index:
                    w[b_index[k]] = w[b_index[k]] + beta(k, x) * z[k]
                elif k not in rho_index:
                    alpha_bar = alpha_bar - beta(k, x) * z[k]
        tau = [tau[j] + w[j] * z[i] for j in range(q)]
        alpha_bar = alpha_bar - c[i] * z[i]
        for j in range(q):
            alpha_bar = alpha_bar - w[j] * theta_hat[j] + d_theta[j] * Gamma[j] * tau[j] + zda[j] * Gamma[j] * w[j]
        if i in rho_index:
            k = rho_index[i]
            a_next = rho_hat[k] * alpha_bar / beta(i, x)
            rho_dot[k] = -coefficient_sign[i] * gamma[k] * alpha_bar * z[i]
        else:
            a_next = alpha_bar / beta(i, x)
        if K >= 2:
            zda = [zda[j] + z[i] * d_theta[j] for j in range(q)]
        a = a_next
    inputs = dict(x=x, theta_hat=theta_hat, rho_hat=rho_hat, yr=yr, c=c, Gamma=Gamma, gamma=gamma)
    for name, value in extra_inputs:
        inputs[name] = [value]
    outputs = dict(u=[a], theta_hat_dot=[Gamma[j] * tau[j] for j in range(q)], rho_hat_dot=rho_dot, z=z)
    return inputs, outputs


def function(name, inputs, outputs, input_names):
    """A CasADi Function with common subexpressions eliminated, for C code generation."""
    output_names = ["u", "theta_hat_dot", "rho_hat_dot", "z"]
    args = [ca.vertcat(*inputs[k]) for k in input_names]
    results = [ca.vertcat(*outputs[k]) for k in output_names]
    return ca.Function(name, args, results, input_names, output_names, {"cse": True})


def ehss(w0, kb):
    """The EHSS controller model (include/backstep/ehss/model.hpp) with ω0, kb symbolic."""
    def beta(i, x):
        return ca.sqrt(1 - kb * x[2]) if i == 2 else (1 if i == 4 else w0)

    def phi(i, x):
        if i == 1:
            return [x[0] ** 2, x[1] ** 2, 0, 0, 0, 0]
        if i == 2:
            return [0, 0, x[1], x[2], 0, 0]
        if i == 4:
            return [0, 0, 0, 0, x[3], x[4]]
        return [0] * 6

    return derive(5, 6, [0, 1, 1, 0, 1], beta, phi, extra_inputs=[("w0", w0), ("kb", kb)])


def chain(n):
    """test::ParametricChain<n> (tests/test_plants.hpp): ẋ_i = x_{i+1} + θ_i sin(x_i)."""
    def phi(i, x):
        out = [0] * n
        out[i] = ca.sin(x[i])
        return out

    return derive(n, n, [0] * n, lambda i, x: 1, phi)
