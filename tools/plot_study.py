#!/usr/bin/env python3
"""Figures of an `ehss_sim study` folder, in the manner of the thesis:

    study_gains_{step,sine}.png       position and error for c_i = 1, 10, 100 (Figs 4.10-4.13)
    study_gamma_{step,sine}.png       position and error for γ = 0.1, 0.5, 1 (Figs 4.14-4.17)
    study_baselines_{step,sine}.png   adaptive vs non-adaptive backstepping vs PID
    study_robustness.png              max |e| over the perturbed plants, per controller
    study_sampled_{step,sine}.png     max |e| against the sample rate, divergence marked
    study_estimates_{step,sine}.png   the robust and modular designs' estimates at 5 kHz with noise
    example266_{tracking,error,input}.png   thesis Figs 2.1-2.3

    python3 tools/plot_study.py results/study
"""
import argparse
import csv
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from plot_trace import read_trace, save  # noqa: E402


def load(path):
    """A trace's columns, or None for a failed (partial) or unreadable one: shown as missing."""
    return read_trace(path)[0]


def overlay(study, case, runs, title, out):
    """Position (with reference) and error of several runs, one colour each."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    reference_drawn = False
    for label, stem in runs:
        d = load(study / f"{case}_{stem}.csv") if (study / f"{case}_{stem}.csv").exists() else None
        if d is None:
            top.plot([], [], label=f"{label} (failed or missing)")
            continue
        if not reference_drawn:
            top.plot(d["t"], d["y_r"] * 1e3, "k-", lw=2.0, alpha=0.35, label="reference")
            reference_drawn = True
        top.plot(d["t"], d["x_L"] * 1e3, lw=1.1, label=label)
        bottom.plot(d["t"], d["e"] * 1e3, lw=1.0, label=label)
    top.set_ylabel("position $x_L$ (mm)")
    bottom.set_ylabel("error e (mm)")
    bottom.set_xlabel("t (s)")
    top.set_title(title)
    if case == "step":
        top.set_xlim(0, 0.6)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    save(fig, out)


def robustness(study, out):
    path = study / "robustness.csv"
    if not path.exists():
        return
    rows = list(csv.DictReader(path.open()))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, case in zip(axes, ("step", "sine")):
        data, labels = [], []
        for controller in ("adaptive", "non-adaptive", "pid"):
            selected = [r for r in rows if r["case"] == case and r["controller"] == controller]
            values = [float(r["max_abs_e"]) * 1e3 for r in selected if r["status"] == "ok"]
            failed = len(selected) - len(values)
            data.append(values if values else [np.nan])
            labels.append(f"{controller}\n({failed} failed)")
        ax.boxplot(data, whis=(5, 95))
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_yscale("log")
        ax.set_ylabel("max |e| (mm)")
        ax.set_title(f"{case}: plants within ±20 % of Table 4.2")
        ax.grid(True, alpha=0.3, which="both")
    save(fig, out)


def sampled(study, out_dir):
    """max |e| against the sample rate (log axes) per controller and noise setting; a diverged
    run is drawn as a cross at the top of the axes, its continuous run as a dashed line."""
    path = study / "sampled.csv"
    if not path.exists():
        return
    rows = list(csv.DictReader(path.open()))
    controllers = []
    for r in rows:
        key = (r["controller"], r["design"])
        if key not in controllers:
            controllers.append(key)
    for case in ("step", "sine"):
        fig, ax = plt.subplots(figsize=(8, 4.8))
        ceiling = max([float(r["max_abs_e"]) for r in rows if r["case"] == case and r["status"] == "ok"] + [1e-3])
        for index, (controller, design) in enumerate(controllers):
            colour = f"C{index}"
            label = controller if controller == "pid" else f"{controller} ({design})"
            selected = [r for r in rows if r["case"] == case and r["controller"] == controller and r["design"] == design]
            continuous = [r for r in selected if float(r["sample_rate_hz"]) == 0.0 and r["status"] == "ok"]
            if continuous:
                ax.axhline(float(continuous[0]["max_abs_e"]) * 1e3, color=colour, ls=":", lw=1.0)
            for noise, marker, style in (("off", "o", "-"), ("on", "s", "--")):
                sampled_rows = sorted((r for r in selected if float(r["sample_rate_hz"]) > 0 and r["noise"] == noise),
                                      key=lambda r: float(r["sample_rate_hz"]))
                ok = [(float(r["sample_rate_hz"]) / 1e3, float(r["max_abs_e"]) * 1e3) for r in sampled_rows if r["status"] == "ok"]
                bad = [float(r["sample_rate_hz"]) / 1e3 for r in sampled_rows if r["status"] != "ok"]
                if ok:
                    ax.plot(*zip(*ok), style, marker=marker, color=colour, ms=4, label=f"{label}, noise {noise}")
                if bad:
                    ax.plot(bad, [ceiling * 1e3 * 3] * len(bad), "x", color=colour, ms=9, mew=2,
                            label=f"{label}, noise {noise}: diverged" if not ok else None)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("sample rate (kHz)")
        ax.set_ylabel("max |e| (mm)")
        ax.set_title(f"{case}: sampled controllers (dotted: continuous; x: diverged)")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(loc="best", fontsize=7)
        save(fig, out_dir / f"study_sampled_{case}.png")


ESTIMATES = ("theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat", "theta5_hat", "theta6_hat",
             "b2_hat", "b3_hat", "rho5_hat")


def estimates(study, out_dir):
    """Each estimate over its initial (nominal) value, robust and modular design side by side,
    from the 5 kHz traces with noise of the sampled study."""
    for case in ("step", "sine"):
        designs = [(design, study / f"{case}_adaptive_cthesis_gamma1_{design}_5kHz_noise.csv")
                   for design in ("robust", "modular")]
        designs = [(design, load(path)) for design, path in designs if path.exists()]
        designs = [(design, d) for design, d in designs if d is not None]
        if not designs:
            continue
        fig, axes = plt.subplots(1, len(designs), figsize=(6.2 * len(designs), 4.4), sharey=True, squeeze=False)
        for ax, (design, d) in zip(axes[0], designs):
            for index, name in enumerate(ESTIMATES):
                start = d[name][0]
                if start == 0.0:
                    continue
                ax.plot(d["t"], d[name] / start, color=f"C{index}", lw=1.0, label=name.replace("_hat", "^"))
            ax.set_xscale("symlog", linthresh=0.01)
            ax.set_xlabel("t (s)")
            ax.set_title(f"{design} design, {case}, 5 kHz, noise")
            ax.grid(True, alpha=0.3, which="both")
        axes[0][0].set_ylabel("estimate / nominal value")
        axes[0][-1].legend(loc="best", fontsize=7, ncol=2)
        save(fig, out_dir / f"study_estimates_{case}.png")


def example266(study, out_dir):
    path = study / "example266.csv"
    if not path.exists():
        return
    d = load(path)
    if d is None:
        return
    for name, columns, ylabel, title in (
            ("tracking", [("y_r", "reference sin 2t", "r-"), ("x1", "$x_1$", "b--")], "position",
             "Fig 2.1: tracking of sin(2t)"),
            ("error", [("e", "$x_1 - y_r$", "b-")], "tracking error", "Fig 2.2: tracking error"),
            ("input", [("u", "u", "k-")], "control input", "Fig 2.3: control input")):
        fig, ax = plt.subplots(figsize=(8, 3.8))
        for column, label, style in columns:
            ax.plot(d["t"], d[column], style, lw=1.1, label=label)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title} (example 2.66, c = [1, 1], Γ = I)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
        save(fig, out_dir / f"example266_{name}.png")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=pathlib.Path, help="folder written by `ehss_sim study`")
    args = parser.parse_args()
    study = args.study
    if not (study / "summary.csv").exists():
        sys.exit(f"plot_study: {study} has no summary.csv: run `ehss_sim study --out {study}` first")
    for case, name in (("step", "0.1 m step"), ("sine", "0.1 sin(t) m")):
        overlay(study, case, [(f"c = {c}", f"adaptive_c{c}_gamma1") for c in (1, 10, 100)],
                f"{name}: effect of the gains c_i (γ = 1)", study / f"study_gains_{case}.png")
        overlay(study, case, [(f"γ = {g}", f"adaptive_c10_gamma{g}") for g in ("0.1", "0.5", "1")],
                f"{name}: effect of the adaptation rate γ (c_i = 10)", study / f"study_gamma_{case}.png")
        overlay(study, case, [("adaptive (thesis gains, γ = 1)", "adaptive_cthesis_gamma1"),
                              ("non-adaptive backstepping (γ = 0)", "non-adaptive_cthesis"),
                              ("PID (±5 mm spool)", "pid")],
                f"{name}: adaptive backstepping and the baselines", study / f"study_baselines_{case}.png")
    robustness(study, study / "study_robustness.png")
    sampled(study, study)
    estimates(study, study)
    example266(study, study)


if __name__ == "__main__":
    main()
