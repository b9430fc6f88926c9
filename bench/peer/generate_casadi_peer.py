#!/usr/bin/env python3
"""Writes the CasADi peer of the EHSS controller and closed loop as C code (ehss_casadi_peer.{c,h}).

The benchmark compares our closed-form and dual-number controllers, and our CVODE simulation,
against what CasADi generates from the same law (casadi_tuning_law.py: the recursion on SX):

  ehss_law_casadi            the tuning-function law alone (the inputs/outputs of the
                             generated C++ law plus ω0 and kb; the gains are inputs of every
                             call, as in the generated C++)
  ehss_closed_loop_rhs       the 17-state closed-loop vector field of the 10 s sine case, exactly
                             as src/scenarios/ehss_simulation.cpp builds it (real plant, thesis "*" nominal
                             set, per-unit scaling, normalized estimates)
  ehss_closed_loop_jacobian  its exact Jacobian d ydot / d y (casadi.jacobian), dense

Usage:  python3 bench/peer/generate_casadi_peer.py --out-dir <folder>
bench/test_casadi_peer.cpp checks the generated code against the C++ controllers and ClosedLoop.
"""
import argparse
import math
import pathlib
import sys
import time

import casadi as ca

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import casadi_tuning_law  # noqa: E402

NAME = "ehss_casadi_peer"
LAW_INPUTS = ["x", "theta_hat", "rho_hat", "yr", "c", "Gamma", "gamma", "w0", "kb"]
LAW_OUTPUTS = ["u", "theta_hat_dot", "rho_hat_dot", "z"]

# ---- the sine case, with the numbers of include/backstep/ehss/parameters.hpp and the defaults
# of src/scenarios/ehss_simulation.cpp, each computed in the same order as the C++ so doubles match ----

# Table 4.2 (PhysicalParameters::thesis_table_4_2).
TABLE = dict(
    S=0.002, Vt=0.001, beta_e=700e6, Ctm=0.1 * 1e-3 / 60.0 / 1e5, C=1.5e-4, Ps=21e6, m=3.3,
    omega_e=255.0, xi_e=0.6, xi1=10.0, xi2=0.3,
)
# PhysicalParameters::nominal(): the controller's "*" set (ω_e, P_s, ξ1, ξ2 known).
NOMINAL = dict(TABLE, S=TABLE["S"] * 0.9, Vt=TABLE["Vt"] * 0.9, beta_e=TABLE["beta_e"] * 1.1,
               Ctm=TABLE["Ctm"] * 0.8, C=TABLE["C"] * 0.9, m=TABLE["m"] * 0.8,
               xi_e=TABLE["xi_e"] * 1.1)
L, X, W0 = 0.1, 1e-3, 100.0             # ehss::Scaling
C_GAINS = [100.0, 100.0, 50.0, 50.0, 50.0]
GAMMA_RATE = 1.0                        # Γ = γ diag(Θ_nom²), γ_k = γ ϱ_nom,k²
SINE_AMPLITUDE_M, SINE_FREQUENCY = 0.1, 1.0
LAMINAR_DROP = 1e-4 * TABLE["Ps"]       # ehss::Plant's C¹ orifice regularization below δ
N_STATES = 5 + 8 + 3 + 1


def nominal_parameters():
    """ControllerModel::parameters_of(nominal): (Θ = [θ1..θ6, b2, b3], ϱ = 1/[b2, b3, b5])."""
    p = NOMINAL
    ratio = p["S"] / p["m"]  # S*/m*
    theta = [
        -p["xi1"] * L / (p["m"] * W0),
        -p["xi2"] * L * W0 / p["m"],
        -ratio * 4.0 * p["beta_e"] * p["S"] / (p["Vt"] * W0),
        -4.0 * p["beta_e"] * p["Ctm"] / p["Vt"],
        -p["omega_e"] * p["omega_e"] / W0,
        -2.0 * p["xi_e"] * p["omega_e"],
    ]
    b = [
        (p["S"] / p["m"]) / ratio,
        ratio * 4.0 * p["beta_e"] * p["C"] * math.sqrt(p["Ps"]) * X / (p["Vt"] * L * W0 * W0),
        p["omega_e"] * p["omega_e"] / W0,
    ]
    return theta + b[:2], [1.0 / bk for bk in b]


def pressure_to_x2():
    """(S*/m*)/(L ω0²): P_L in Pa → per-unit x2 (ControllerModel)."""
    return (NOMINAL["S"] / NOMINAL["m"]) / (L * W0 * W0)


def law_function():
    inputs, outputs = casadi_tuning_law.ehss(ca.SX.sym("w0"), ca.SX.sym("kb"))
    return casadi_tuning_law.function("ehss_law_casadi", inputs, outputs, LAW_INPUTS)


def orifice_root(drop):
    """sgn(Δp)√|Δp| for |Δp| ≥ δ, the C¹ odd cubic inside (ehss::Plant::orifice_root).

    SX's if_else evaluates both branches, and their derivatives meet as 0·(branch'): the square
    roots get arguments clamped to ≥ δ so that an untaken branch is never NaN."""
    d = LAMINAR_DROP
    s = drop / d
    cubic = math.sqrt(d) * (1.25 * s - 0.25 * s * s * s)
    return ca.if_else(drop >= d, ca.sqrt(ca.fmax(drop, d)),
                      ca.if_else(drop <= -d, -ca.sqrt(ca.fmax(-drop, d)), cubic))


def plant_derivative(x, u_m):
    """ehss::Plant::derivative for the real plant (orifice sign switch, thesis friction only)."""
    p = TABLE
    position, velocity, pressure, spool, spool_velocity = (x[i] for i in range(5))
    sign = ca.if_else(spool < 0, -1.0, 1.0)
    flow = p["C"] * spool * orifice_root(p["Ps"] - sign * pressure)
    friction = p["xi1"] * position * position + p["xi2"] * velocity * velocity
    we = p["omega_e"]
    return [
        velocity,
        (p["S"] * pressure - friction) / p["m"],
        4.0 * p["beta_e"] / p["Vt"] * (flow - p["S"] * velocity - p["Ctm"] * pressure),
        spool_velocity,
        we * we * (u_m - spool) - 2.0 * p["xi_e"] * we * spool_velocity,
    ]


def closed_loop(law):
    """ydot(t, y) of sim::ClosedLoop for the sine case, y = [x̄ | Θ̂/|Θ_nom| | ϱ̂/|ϱ_nom| | Q]."""
    theta_nom, rho_nom = nominal_parameters()
    theta_scale = [abs(v) for v in theta_nom]
    rho_scale = [abs(v) for v in rho_nom]
    k2 = pressure_to_x2()
    kb = 1.0 / (k2 * NOMINAL["Ps"])  # ControllerModel::beta_coefficient

    t = ca.SX.sym("t")
    y = ca.SX.sym("y", N_STATES)
    xbar = y[0:5]
    theta_hat = y[5:13] * ca.DM(theta_scale)
    rho_hat = y[13:16] * ca.DM(rho_scale)

    # y_r = (0.1/L) sin(t) per unit and its exact derivatives in the symbolic t.
    yr = [(SINE_AMPLITUDE_M / L) * ca.sin(SINE_FREQUENCY * t)]
    for _ in range(5):
        yr.append(ca.jacobian(yr[-1], t))

    u, theta_hat_dot, rho_hat_dot, z = law(
        xbar, theta_hat, rho_hat, ca.vertcat(*yr), ca.DM(C_GAINS),
        ca.DM([GAMMA_RATE * v * v for v in theta_nom]), ca.DM([GAMMA_RATE * v * v for v in rho_nom]),
        W0, kb)

    # Per unit → SI, the plant, SI → per unit (ControllerModel::to_physical / to_model).
    physical = [xbar[0] * L, xbar[1] * L * W0, xbar[2] / k2, xbar[3] * X, xbar[4] * X * W0]
    dx = plant_derivative(physical, X * u)
    xbar_dot = [dx[0] / L, dx[1] / (L * W0), dx[2] * k2, dx[3] / X, dx[4] / (X * W0)]

    ydot = ca.vertcat(*xbar_dot, theta_hat_dot / ca.DM(theta_scale), rho_hat_dot / ca.DM(rho_scale),
                      ca.sum1(ca.DM(C_GAINS) * z * z))
    rhs = ca.Function("ehss_closed_loop_rhs", [t, y], [ydot], ["t", "y"], ["ydot"], {"cse": True})
    jacobian = ca.Function("ehss_closed_loop_jacobian", [t, y], [ca.densify(ca.jacobian(ydot, y))],
                           ["t", "y"], ["jacobian"], {"cse": True})
    return rhs, jacobian


def header_comment(functions):
    counts = "".join(f" *   {f.name()}: {f.n_instructions()} instructions\n" for f in functions)
    return f"""/* GENERATED by bench/peer/generate_casadi_peer.py (CasADi {ca.__version__}) from
 * bench/peer/casadi_tuning_law.py: do not edit. SX with common subexpressions eliminated (cse):
{counts} *
 * Call convention (CasADi): f(arg, res, iw, w, mem) with arg[i] / res[i] pointing to dense
 * double arrays, iw/w work arrays of <f>_SZ_IW / <f>_SZ_W entries; returns 0 on success.
 *
 * ehss_law_casadi: the EHSS tuning-function law in the layout of the C++ fast path
 *   (backstep::ehss::detail::TuningLaw::evaluate, plus w0 and kb), one input/output per argument:
 *   arg[0] x (5, per unit)       arg[1] theta_hat (8: th1..th6, b2, b3)
 *   arg[2] rho_hat (3: rho2, rho3, rho5)       arg[3] yr (6: y_r .. y_r^(5), per unit)
 *   arg[4] c (5)   arg[5] Gamma (8, diagonal of Gamma)   arg[6] gamma (3)
 *   arg[7] w0 (1)  arg[8] kb (1: beta = sqrt(1 - kb x2))
 *   res[0] u (1)   res[1] theta_hat_dot (8)   res[2] rho_hat_dot (3)   res[3] z (5)
 *
 * ehss_closed_loop_rhs: arg[0] t (1, s), arg[1] y (17) -> res[0] ydot (17), the closed loop of
 *   the 10 s sine case as sim::ClosedLoop defines it:
 *   y = [x per unit (5) | theta_hat ./ |Theta_nom| (8) | rho_hat ./ |rho_nom| (3) | Q].
 * ehss_closed_loop_jacobian: same arguments -> res[0] d ydot / d y (17 x 17, dense,
 *   column-major: entry (i, j) at i + 17 j), exact.
 */
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", required=True, type=pathlib.Path,
                        help="folder that receives ehss_casadi_peer.c and ehss_casadi_peer.h")
    args = parser.parse_args()

    started = time.time()
    law = law_function()
    rhs, jacobian = closed_loop(law)
    functions = [law, rhs, jacobian]

    args.out_dir.mkdir(parents=True, exist_ok=True)
    generator = ca.CodeGenerator(NAME, {"with_header": True, "casadi_real": "double"})
    for function in functions:
        generator.add(function)
    generator.generate(str(args.out_dir) + "/")

    # The header documents the argument layouts; the .c carries the same note.
    for suffix in (".h", ".c"):
        path = args.out_dir / (NAME + suffix)
        path.write_text(header_comment(functions) + path.read_text())
    print(f"generate_casadi_peer: wrote {args.out_dir / NAME}.{{c,h}} "
          f"({', '.join(f'{f.name()} {f.n_instructions()}' for f in functions)} instructions) "
          f"in {time.time() - started:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
