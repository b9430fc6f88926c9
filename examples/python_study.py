"""A notebook-style tour of the backstep Python package: simulate the EHSS step, plot its
trace, then run a small robustness study on a Dask LocalCluster.

    python3 -m pip install .[distributed] matplotlib     # once, from the repository root
    python3 examples/python_study.py --out results/python-example --draws 4

Writes OUT/step.png (position and reference, tracking error, spool command) and
OUT/robustness.parquet, and prints the worst tracking error per case and controller.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt

import backstep
from backstep import distributed, ehss


def plot_step(out: pathlib.Path) -> pathlib.Path:
    result = ehss.simulate(case="step")  # ehss_sim's defaults: thesis gains, γ = 1, real plant
    trace = result.trace
    m = result.metrics
    print(f"step: max|e| = {m['max_abs_error_m']:.3e} m, rms e = {m['rms_error_m']:.3e} m, "
          f"{result.statistics['steps']} CVODE steps, {m['wall_time_s']:.2f} s")
    t = trace["t"]
    figure, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 7))
    axes[0].plot(t, trace["y_r"] * 1e3, "--", label="reference $y_r$")
    axes[0].plot(t, trace["x_L"] * 1e3, label="position $x_L$")
    axes[0].set_ylabel("mm")
    axes[0].legend()
    axes[1].plot(t, trace["e"] * 1e6)
    axes[1].set_ylabel("error $e$ (µm)")
    axes[2].plot(t, trace["u"] * 1e3)
    axes[2].set_ylabel("spool command $u$ (mm)")
    axes[2].set_xlabel("t (s)")
    figure.suptitle("EHSS 0.1 m step, adaptive backstepping with tuning functions")
    figure.tight_layout()
    path = out / "step.png"
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def robustness_study(out: pathlib.Path, draws: int) -> None:
    path = out / "robustness.parquet"
    table = distributed.robustness(
        draws, out=str(path), n_workers=2,
        on_draw=lambda draw, done, total: print(f"  draw {draw} done ({done}/{total})"))
    print(f"{len(table)} runs -> {path}")
    worst = table.assign(failed=table["status"] == "failed").groupby(["case", "controller"]).agg(
        median=("max_abs_e", "median"), worst=("max_abs_e", "max"), failed=("failed", "sum"))
    print("max |e| (m) over the draws that completed, and the failed runs:")
    print(worst.to_string(float_format=lambda v: f"{v:.3e}"))
    failed = table[table["status"] == "failed"]
    for _, row in failed.iterrows():
        print(f"  failed: {row['run']} at t = {row['diverged_at_s']:g} s: {row['failure']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="results/python-example", help="output folder (created)")
    parser.add_argument("--draws", type=int, default=4, help="robustness draws (each: 6 runs)")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"backstep {backstep.__version__}")
    print(f"plot -> {plot_step(out)}")
    robustness_study(out, args.draws)


if __name__ == "__main__":  # Dask's worker processes import this file: run only as a script
    main()
