#!/usr/bin/env python3
"""Prints the benchmark results (Google Benchmark JSON from backstep_bench) as Markdown tables.

Usage:  python3 bench/summarize.py results/benchmarks.json
Each benchmark is summarized by its fastest repetition, in real time (on a shared machine
noise only adds time, and the median still moved by 20 % between runs); counters are taken from
the same entry. Without the individual repetitions in the file, the median aggregate is used.
"""
import argparse
import json
import math
import pathlib
import platform
import re
import subprocess

TO_NS = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}


def cpu_model():
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        match = re.search(r"^Model name:\s*(.+)$", out, re.MULTILINE)
        if match:
            return match.group(1).strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown CPU"


def load(path):
    """{family/argument name without run options: entry} with the fastest (or only) run."""
    data = json.loads(pathlib.Path(path).read_text())
    fastest, medians = {}, {}
    for entry in data["benchmarks"]:
        # "BM_X/iterations:3/repeats:3" -> "BM_X"; "BM_ChainStep_Dual/4" stays.
        name = "/".join(part for part in entry["run_name"].split("/")
                        if not re.match(r"(iterations|repeats|min_time):", part))
        if entry.get("run_type") == "aggregate":
            if entry.get("aggregate_name") == "median":
                medians[name] = entry
        elif entry.get("error_occurred"):
            fastest.setdefault(name, entry)  # failed: then there is nothing faster to report
        elif name not in fastest or time_ns(entry) < time_ns(fastest[name]):
            fastest[name] = entry
    return data["context"], {**medians, **fastest}


def time_ns(entry):
    if entry is None or entry.get("error_occurred"):
        return math.nan
    return entry["real_time"] * TO_NS[entry["time_unit"]]


def failure(entry):
    if entry is None:
        return "not run"
    return entry.get("error_message", "error") if entry.get("error_occurred") else None


def number(value, digits=3):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if abs(value) >= 100 or value == int(value):
        return f"{value:,.0f}"
    return f"{value:.{digits}g}"


def counter(entry, key):
    if entry is None or entry.get("error_occurred") or key not in entry:
        return math.nan
    return entry[key]


def ratio(a, b):
    return a / b if b and not math.isnan(a) and not math.isnan(b) else math.nan


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", type=pathlib.Path)
    args = parser.parse_args()
    context, runs = load(args.json)
    lines = [
        f"### backstep benchmarks: {cpu_model()}",
        "",
        f"{context.get('num_cpus', '?')} CPUs at {context.get('mhz_per_cpu', '?')} MHz, "
        f"{context.get('date', '')}. Fastest of the repetitions, real time.",
        "",
    ]

    # ---- one controller step ----
    steps = [("HandCoded", "ehss::FastController (generated closed form)"),
             ("Dual", "TuningFunctionController (nested duals)"),
             ("CasadiGenerated", "CasADi SX code generation")]
    lines += ["| EHSS controller step (sine run, t = 5 s) | ns/step | heap allocs/step | u |",
              "|---|---:|---:|---:|"]
    step_ns = {}
    for key, what in steps:
        entry = runs.get(f"BM_EhssStep_{key}")
        step_ns[key] = time_ns(entry)
        why = failure(entry)
        cells = (f"{why}", "", "") if why else (number(step_ns[key]),
                                                number(counter(entry, "heap_allocs_per_step")),
                                                f"{counter(entry, 'u'):.9g}")
        lines.append(f"| {key}: {what} | " + " | ".join(cells) + " |")
    lines += ["",
              f"HandCoded / CasADi = {number(ratio(step_ns['HandCoded'], step_ns['CasadiGenerated']))}, "
              f"Dual / CasADi = {number(ratio(step_ns['Dual'], step_ns['CasadiGenerated']))}",
              ""]

    # ---- one closed-loop RHS / Jacobian evaluation ----
    lines += ["| Sine closed loop at the same state | ns/call | heap allocs/call |",
              "|---|---:|---:|"]
    for name, what in [("BM_EhssClosedLoopRhs_Ours", "RHS: sim::ClosedLoop (FastController + plant)"),
                       ("BM_EhssClosedLoopRhs_CasadiPeer", "RHS: CasADi peer"),
                       ("BM_EhssClosedLoopJacobian_CasadiPeer", "exact 17x17 Jacobian: CasADi peer")]:
        entry = runs.get(name)
        why = failure(entry)
        lines.append(f"| {what} | {why or number(time_ns(entry))} | "
                     f"{'' if why else number(counter(entry, 'heap_allocs_per_step'))} |")
    lines += ["", "(CVODE's difference-quotient Jacobian costs 17 RHS calls.)", ""]

    # ---- the generic controller against the order ----
    chain = sorted(((int(name.rsplit("/", 1)[1]), entry) for name, entry in runs.items()
                    if name.startswith("BM_ChainStep_Dual/")), key=lambda item: item[0])
    lines += ["| ParametricChain n (generic controller) | ns/step | heap allocs/step |",
              "|---:|---:|---:|"]
    for n, entry in chain:
        why = failure(entry)
        lines.append(f"| {n} | {why or number(time_ns(entry))} | "
                     f"{'' if why else number(counter(entry, 'heap_allocs_per_step'))} |")
    lines.append("")

    # ---- the 10 s sine simulation ----
    simulations = [("Ours", "run_ehss_simulation, FastController, DQ Jacobian"),
                   ("CasadiPeer", "CasADi RHS + exact Jacobian"),
                   ("CasadiPeerDQ", "CasADi RHS, DQ Jacobian")]
    lines += ["| 10 s sine simulation | wall ms | CVODE steps | RHS evals | Jacobian evals "
              "| final x_L (m) | x_L - converged (m) | heap allocs/run |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    wall = {}
    final = {}
    for key, what in simulations:
        entry = runs.get(f"BM_EhssSineSimulation_{key}")
        wall[key] = time_ns(entry) / 1e6
        final[key] = counter(entry, "final_x_L_m")
        why = failure(entry)
        if why:
            lines.append(f"| {key}: {what} | {why} | | | | | | |")
            continue
        lines.append(f"| {key}: {what} | {number(wall[key])} "
                     f"| {number(counter(entry, 'integrator_steps'))} "
                     f"| {number(counter(entry, 'rhs_evals'))} "
                     f"| {number(counter(entry, 'jacobian_evals'))} "
                     f"| {final[key]:.12g} "
                     f"| {counter(entry, 'final_x_L_error_m'):.2e} "
                     f"| {number(counter(entry, 'heap_allocs_per_run'))} |")
    lines += ["",
              f"Wall time Ours / CasadiPeer = {number(ratio(wall['Ours'], wall['CasadiPeer']))}, "
              f"Ours / CasadiPeerDQ = {number(ratio(wall['Ours'], wall['CasadiPeerDQ']))}; "
              f"|final x_L, Ours - CasadiPeer| = {number(abs(final['Ours'] - final['CasadiPeer']))} m "
              "(converged: the same case at rtol 1e-12, atol 1e-14)", ""]

    # ---- the sampled-data controller (issue 11) ----
    lines += sampled_section(runs, wall_default_ms=wall["Ours"])
    print("\n".join(lines))


def sampled_section(runs, wall_default_ms):
    """The modular design sampled with noise, ARKODE or CVODE between samples, against the
    continuous runs."""
    continuous = runs.get("BM_EhssSineSimulation_Continuous_Gamma0")
    wall_continuous_ms = time_ns(continuous) / 1e6

    def arguments(name):  # "BM_EhssSineSimulation_Sampled/hz:5000/cvode:1/..." -> (5000, 1)
        fields = dict(part.split(":", 1) for part in name.split("/")[1:] if ":" in part)
        return int(fields.get("hz", 0)), int(fields.get("cvode", 0))

    sampled = sorted(((arguments(name), entry) for name, entry in runs.items()
                      if name.startswith("BM_EhssSineSimulation_Sampled/")), key=lambda item: item[0])
    rows = [("continuous thesis design, γ = 0 (CVODE)", continuous)]
    rows += [(f"modular, noise, {rate / 1000:g} kHz, {'CVODE' if cvode else 'ARKODE'} between samples", entry)
             for (rate, cvode), entry in sampled]
    lines = ["| 10 s sine | wall ms | integrator steps | RHS evals "
             "| Jacobian evals | final x_L (m) | x_L - converged (m) | heap allocs/run "
             "| wall / continuous γ = 0 | wall / continuous γ = 1 (Ours) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for what, entry in rows:
        why = failure(entry)
        if why:
            lines.append(f"| {what} | {why} | | | | | | | | |")
            continue
        wall_ms = time_ns(entry) / 1e6
        lines.append(f"| {what} | {number(wall_ms)} "
                     f"| {number(counter(entry, 'integrator_steps'))} "
                     f"| {number(counter(entry, 'rhs_evals'))} "
                     f"| {number(counter(entry, 'jacobian_evals'))} "
                     f"| {counter(entry, 'final_x_L_m'):.12g} "
                     f"| {counter(entry, 'final_x_L_error_m'):.2e} "
                     f"| {number(counter(entry, 'heap_allocs_per_run'))} "
                     f"| {number(ratio(wall_ms, wall_continuous_ms))} "
                     f"| {number(ratio(wall_ms, wall_default_ms))} |")
    by_key = {key: entry for key, entry in sampled}
    speedups = []
    for (rate, cvode), entry in sampled:
        if cvode or (rate, 1) not in by_key:
            continue
        speedups.append(f"{rate / 1000:g} kHz {number(ratio(time_ns(by_key[(rate, 1)]), time_ns(entry)))}")
    lines += ["",
              "Sampled: the modular design's identifier, Kalman filter and dual-number law at every "
              "sample, the 5-state plant integrated between samples under the held command; "
              "continuous: the 17-state closed loop. Wall CVODE / ARKODE between samples: "
              + (", ".join(speedups) or "n/a") + "."]
    return lines


if __name__ == "__main__":
    main()
