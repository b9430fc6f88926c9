#!/usr/bin/env python3
"""Writes the CasADi peer of the chain benchmark's controller, test::ParametricChain<n>, as C code
(chain<n>_casadi_peer.{c,h}: function chain<n>_law_casadi, CasADi SX with cse).

Arguments of chain<n>_law_casadi, as backstep_generated::Chain<n>Law::evaluate takes them:
arg x (n), theta_hat (n), yr (n+1), c (n), Gamma (n, the diagonal); res u (1), theta_hat_dot (n),
rho_hat_dot (0), z (n). Usage:  generate_casadi_chain_peer.py --order N --out-dir DIR
"""
import argparse
import pathlib
import sys
import time

import casadi as ca

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import casadi_tuning_law  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--order", required=True, type=int)
    parser.add_argument("--out-dir", required=True, type=pathlib.Path)
    args = parser.parse_args()
    if not 1 <= args.order <= 12:
        parser.error("--order must be 1..12")
    started = time.time()
    name = f"chain{args.order}"
    inputs, outputs = casadi_tuning_law.chain(args.order)
    law = casadi_tuning_law.function(f"{name}_law_casadi", inputs, outputs,
                                     ["x", "theta_hat", "yr", "c", "Gamma"])
    args.out_dir.mkdir(parents=True, exist_ok=True)
    generator = ca.CodeGenerator(f"{name}_casadi_peer", {"with_header": True, "casadi_real": "double"})
    generator.add(law)
    generator.generate(str(args.out_dir) + "/")
    print(f"generate_casadi_chain_peer: n = {args.order}: {law.n_instructions()} instructions, "
          f"{time.time() - started:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
