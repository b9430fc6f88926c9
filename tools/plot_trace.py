#!/usr/bin/env python3
"""Plots an ehss_sim trace in the manner of the thesis' Figs 4.4-4.9.

    python3 tools/plot_trace.py results/ehss_step.csv [--out-dir results] [--title "Step"]

writes <stem>_position.png (position and reference, with a zoom on the transient for a step),
<stem>_error.png (tracking error e = x_L - y_r) and <stem>_control.png (spool command u).
"""
import argparse
import math
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_trace(path):
    """(columns as a dict of numpy arrays, None) or (None, why it cannot be plotted)."""
    text = pathlib.Path(path).read_text().splitlines()
    comments = [line for line in text if line.startswith("#")]
    if comments:
        return None, f"{path} is marked partial: {comments[-1]}"
    if len(text) < 3:
        return None, f"{path} has no rows"
    names = text[0].split(",")
    data = np.loadtxt(text[1:], delimiter=",", ndmin=2)
    if data.shape[1] != len(names):
        return None, f"{path}: {data.shape[1]} values per row, {len(names)} columns"
    if not np.all(np.isfinite(data)):
        return None, f"{path} contains non-finite values"
    return {name: data[:, k] for k, name in enumerate(names)}, None


def load(path):
    """Columns of a trace; refuses partial or non-finite traces."""
    trace, problem = read_trace(path)
    if trace is None:
        sys.exit(f"plot_trace: {problem}")
    return trace


def save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trace", help="CSV written by ehss_sim")
    parser.add_argument("--out-dir", default=None, help="folder for the PNGs (default: beside the trace)")
    parser.add_argument("--title", default=None)
    args = parser.parse_args()

    trace = pathlib.Path(args.trace)
    d = load(trace)
    out_dir = pathlib.Path(args.out_dir) if args.out_dir else trace.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = trace.stem
    title = args.title or stem
    t, y_r, x_L, e, u = d["t"], d["y_r"], d["x_L"], d["e"], d["u"]
    is_step = abs(y_r[-1] - y_r.max()) < 1e-9 and abs(y_r[-1]) > 0 and np.ptp(y_r[len(y_r) // 2:]) < 1e-9 * abs(y_r[-1])

    # Position and reference (Fig 4.4 / 4.7).
    if is_step:
        fig, (full, zoom) = plt.subplots(1, 2, figsize=(11, 4))
    else:
        fig, full = plt.subplots(figsize=(8, 4))
        zoom = None
    for ax in [a for a in (full, zoom) if a is not None]:
        ax.plot(t, y_r * 1e3, "r-", lw=1.2, label="reference $y_r$")
        ax.plot(t, x_L * 1e3, "b--", lw=1.2, label="position $x_L$")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("position (mm)")
        ax.grid(True, alpha=0.3)
    full.set_title(f"{title}: position tracking")
    full.legend(loc="best")
    if zoom is not None:
        reach = t[np.argmax(y_r >= 0.98 * y_r[-1])]
        zoom.set_xlim(0, min(t[-1], 2.0 * reach))
        zoom.axvline(reach, color="gray", lw=0.8, ls=":")
        zoom.set_title(f"transient (98 % of the reference at {reach:.3f} s)")
    save(fig, out_dir / f"{stem}_position.png")

    # Tracking error (Fig 4.5 / 4.8).
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, e * 1e3, "b-", lw=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("e = $x_L - y_r$ (mm)")
    rms = math.sqrt(float(np.mean(e ** 2)))
    ax.set_title(f"{title}: tracking error (max |e| = {np.abs(e).max() * 1e3:.3g} mm, RMS {rms * 1e3:.3g} mm)")
    ax.grid(True, alpha=0.3)
    save(fig, out_dir / f"{stem}_error.png")

    # Control effort (Fig 4.6 / 4.9).
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, u * 1e3, "k-", lw=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("spool command u (mm)")
    ax.set_title(f"{title}: control effort (peak |u| = {np.abs(u).max() * 1e3:.3g} mm)")
    ax.grid(True, alpha=0.3)
    save(fig, out_dir / f"{stem}_control.png")


if __name__ == "__main__":
    main()
