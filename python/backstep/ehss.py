"""The electro-hydraulic servo system (EHSS) of the thesis under the adaptive tuning-function
controller: one simulation, the studies, the parameter sets.

Every run is the compiled C++ of the ``ehss_sim`` command line, with the global interpreter
lock released: Python threads simulate in parallel.
"""

from __future__ import annotations

import numbers
import operator
import threading
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _core
from ._errors import InvalidArgument, SimulationError

__all__ = [
    "SimulationResult",
    "simulate",
    "study",
    "robustness",
    "robustness_draw",
    "parameter_sets",
    "DEFAULT_GAINS",
    "DEFAULT_STUDY_SEED",
]

#: c1..c5 (1/s), the thesis' gains and ehss_sim's default.
DEFAULT_GAINS = (100.0, 100.0, 50.0, 50.0, 50.0)
#: The seed of ``ehss_sim study``'s robustness draws.
DEFAULT_STUDY_SEED = 20261213

_LONG_MAX = 2**63 - 1
_UINT64_MAX = 2**64 - 1  # a study's seed (draws are seed + draw)
_MAX_SEED = _core.MAX_SEED  # a scenario's noise seed (a TOML integer)
_MAX_ROWS_LIMIT = _core.MAX_ROWS_LIMIT
_MAX_DELAY_SAMPLES = _core.MAX_DELAY_SAMPLES
_MAX_SAMPLES_LIMIT = _core.MAX_SAMPLES_LIMIT
_MAX_JOBS = 256
_MAX_DRAWS = 10_000


@dataclass
class SimulationResult:
    """One run: the trace, its metrics and CVODE's statistics.

    ``trace`` maps each column of ``ehss_sim``'s CSV (``t``, ``y_r``, ``x_L`` ... in SI units,
    see docs/python.md) to a NumPy array, or is a pandas DataFrame when asked for. ``metrics``:
    max_abs_error_m, rms_error_m, final_abs_error_m, peak_abs_u_m, peak_abs_load_pressure_pa,
    settling_time_s (step; None for the sine), rms_error_after_2s_m (None for runs shorter than
    2 s), rows, wall_time_s, generated_law (the law ran on generated code). ``statistics``:
    CVODE's counters (steps, rhs_evaluations, ...).
    ``modes``: the linearized loop's modes every 10 ms (``modes=True``), else None.
    ``estimates``: the modular design's identified parameters at the end of the run, per unit,
    by name (theta1 ... theta6, b2, b3, b5): value, sd, truth (the simulated rig's), at_bound;
    empty for the other designs.
    """

    trace: Any
    metrics: Dict[str, Any]
    statistics: Dict[str, Any]
    modes: Any = None
    columns: List[str] = field(default_factory=list)
    estimates: Dict[str, Dict[str, Any]] = field(default_factory=dict)


# ---- argument checks: types here, values in the C++ library (the CLI's rules) ----------------


def _real(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidArgument(name, f"{name}: {value!r} is not a number")
    try:
        return float(value)
    except OverflowError:
        raise InvalidArgument(name, f"{name}: is out of range, got {value} (beyond what a double holds)") from None


def _integer(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidArgument(name, f"{name}: must be an integer from {lo} to {hi}, got {value!r}")
    value = operator.index(value)
    if not lo <= value <= hi:
        raise InvalidArgument(name, f"{name}: must be an integer from {lo} to {hi}, got {value}")
    return value


def _choice(name: str, value, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InvalidArgument(name, f"{name}: must be one of {', '.join(choices)}, got {value!r}")
    return value


def _gains(value) -> List[float]:
    if isinstance(value, str):  # "100,100,50,50,50", as on the command line
        items = value.split(",")
        try:
            return [float(item) for item in items] if value.strip() else []
        except ValueError:
            raise InvalidArgument("gains", f"gains: expected 5 comma-separated numbers, got {value!r}") from None
    try:
        items = list(value)
    except TypeError:
        raise InvalidArgument("gains", f"gains: expected 5 numbers c1,...,c5, got {value!r}") from None
    return [_real("gains", item) for item in items]


def _noise(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str) and value in ("on", "off"):
        return value == "on"
    raise InvalidArgument("noise", f"noise: must be True, False, 'on' or 'off', got {value!r}")


def _table(rows: List[Dict[str, Any]], as_frame: bool):
    """Rows as a dict of columns (lists; None where a row lacks the column), or a pandas
    DataFrame."""
    columns: Dict[str, list] = {}
    for row in rows:
        for key in row:
            columns.setdefault(key, [])
    for row in rows:
        for key, column in columns.items():
            column.append(row.get(key))
    return _pandas().DataFrame(columns) if as_frame else columns


def _pandas():
    try:
        import pandas
    except ImportError:
        raise ImportError("as_frame=True needs pandas: python3 -m pip install pandas") from None
    return pandas


def _option_error(error) -> InvalidArgument:
    option, message = error.args
    name = option.replace("-", "_")
    return InvalidArgument(name, name + message[len(option):])


def _jobs(jobs) -> int:
    if jobs is None:
        return min(_core.hardware_threads(), _MAX_JOBS)
    return _integer("jobs", jobs, 1, _MAX_JOBS)


# ---- one run ---------------------------------------------------------------------------------


def simulate(
    case: str = "step",
    duration: Optional[float] = None,
    gains: Union[Sequence[float], str] = DEFAULT_GAINS,
    gamma: float = 1.0,
    plant: str = "real",
    sample_rate: Optional[float] = None,
    noise: Union[bool, str] = False,
    seed: int = 0,
    design: str = "thesis",
    *,
    controller: str = "closed-form",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    output_step: float = 1e-3,
    max_steps: int = 500_000,
    max_rows: int = 10_000_000,
    max_samples: int = 100_000_000,
    noise_scale: float = 1.0,
    delay_samples: int = 0,
    spool_limit: Optional[float] = None,
    modes: bool = False,
    sensors: Union[Sequence[str], str] = "x_L,P_L,x_v",
    position_resolution: float = 1e-6,
    estimates: str = "identified",
    integrator: str = "arkode",
    as_frame: bool = False,
) -> SimulationResult:
    """Simulate the EHSS closed loop, as ``ehss_sim`` does with the same options.

    Arguments (``ehss_sim`` flag in brackets; docs/python.md has the table):
      case: "step" (0.1 m, 6th-order prefilter) or "sine" (0.1 sin t m)  [--case]
      duration: simulated time, s; None: 2 for the step, 10 for the sine  [--duration]
      gains: c1..c5 in 1/s, five positive numbers or "c1,c2,c3,c4,c5"  [--gains]
      gamma: adaptation rate γ (Γ = γ diag(Θ_nom²)); 0: no adaptation  [--gamma]
      plant: "real" (the thesis plant) or "matched" (the controller's model class)  [--plant]
      sample_rate: Hz; None or 0: the controller inside the ODE, else sampled (ZOH)  [--sample-rate]
      noise: sensor noise of a sampled run (True/"on")  [--noise]
      seed: of the noise, 0 .. 2**63-1  [--seed]
      design: "thesis", "robust" or "modular"  [--design]
      controller: "closed-form" or "dual"  [--controller]
      rtol, atol: CVODE tolerances (atol per unit)  [--rtol, --atol]
      output_step: output grid step, s  [--output-step]
      max_steps: CVODE steps between two output times  [--max-steps]
      max_rows: refuse a run that would give more rows  [--max-rows]
      max_samples: refuse a sampled run that would take more samples  [--max-samples]
      noise_scale: factor on the noise's σ  [--noise-scale]
      delay_samples: computation delay of a sampled run, samples  [--delay-samples]
      spool_limit: saturate the spool command at ±spool_limit m; None: none  [--spool-limit]
      modes: also linearize the continuous loop every 10 ms (result.modes)  [--modes]
      sensors: states a sampled controller reads, from x_L, v_L, P_L, x_v, v_v (a list or
        "x_L,P_L,x_v"), or "all"  [--sensors]
      position_resolution: resolution of the position sensor, m; 0: none  [--position-resolution]
      estimates: the modular design's parameters, "identified" or "true" (the oracle)  [--estimates]
      integrator: between samples, "arkode" (one-step Runge-Kutta) or "cvode" (BDF)  [--integrator]
      as_frame: the trace (and modes) as pandas DataFrames instead of dicts of arrays

    Raises InvalidArgument (a ValueError) naming the argument where ``ehss_sim`` exits 2, and
    SimulationError with the simulated time and the reason where it exits 3.
    """
    options = _core.RunOptions()
    options.case = _choice("case", case, ("step", "sine"))
    options.duration = None if duration is None else _real("duration", duration)
    options.gains = _gains(gains)
    options.gamma = _real("gamma", gamma)
    options.plant = _choice("plant", plant, ("real", "matched"))
    options.controller = _choice("controller", controller, ("closed-form", "dual"))
    options.rtol = _real("rtol", rtol)
    options.atol = _real("atol", atol)
    options.output_step = _real("output_step", output_step)
    options.max_steps = _integer("max_steps", max_steps, 1, _LONG_MAX)
    options.max_rows = _integer("max_rows", max_rows, 1, _MAX_ROWS_LIMIT)
    options.max_samples = _integer("max_samples", max_samples, 1, _MAX_SAMPLES_LIMIT)
    options.sample_rate = 0.0 if sample_rate is None else _real("sample_rate", sample_rate)
    options.noise = _noise(noise)
    options.noise_scale = _real("noise_scale", noise_scale)
    options.seed = _integer("seed", seed, 0, _MAX_SEED)
    options.delay_samples = _integer("delay_samples", delay_samples, 0, _MAX_DELAY_SAMPLES)
    options.spool_limit = None if spool_limit is None else _real("spool_limit", spool_limit)
    if not isinstance(modes, (bool, np.bool_)):
        raise InvalidArgument("modes", f"modes: must be True or False, got {modes!r}")
    options.modes = bool(modes)
    options.design = _choice("design", design, ("thesis", "robust", "modular"))
    if isinstance(sensors, str):
        options.sensors = sensors
    elif isinstance(sensors, Sequence) and all(isinstance(name, str) for name in sensors):
        options.sensors = ",".join(sensors)
    else:
        raise InvalidArgument("sensors", f"sensors: must be names or a comma-separated text, got {sensors!r}")
    options.position_resolution = _real("position_resolution", position_resolution)
    options.estimates = _choice("estimates", estimates, ("identified", "true"))
    options.integrator = _choice("integrator", integrator, ("arkode", "cvode"))
    if as_frame:
        _pandas()  # before the run, not after it
    out = _run_interruptibly(options)

    columns = list(out["trace"])
    trace = out["trace"]
    mode_table = out["modes"]
    if as_frame:
        pandas = _pandas()
        trace = pandas.DataFrame(trace, columns=columns)
        if mode_table is not None:
            mode_table = pandas.DataFrame(mode_table)
    result = SimulationResult(trace, out["metrics"], out["statistics"], mode_table, columns, out["estimates"])
    if not out["completed"]:
        raise SimulationError(out["last_output_time_s"], out["failure"], result)
    return result


def _run_interruptibly(options):
    """_core.simulate; in the main thread on a helper thread, so that a KeyboardInterrupt
    (Ctrl-C, a notebook's interrupt) stops the run at its next row and is raised at once."""
    def run(stop=None):
        try:
            return _core.simulate(options, stop)
        except _core.OptionError as error:
            raise _option_error(error) from None

    if threading.current_thread() is not threading.main_thread():
        return run()
    stop = _core.StopToken()
    outcome = {}

    def target():
        try:
            outcome["value"] = run(stop)
        except BaseException as error:  # handed to the caller's thread
            outcome["error"] = error

    worker = threading.Thread(target=target, name="backstep-simulate", daemon=True)
    worker.start()
    try:
        worker.join()
    except KeyboardInterrupt:
        stop.request()
        worker.join()
        raise
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


# ---- parameter sets --------------------------------------------------------------------------


def parameter_sets() -> Dict[str, Dict[str, float]]:
    """The thesis' Table 4.2 (the simulated plant), the controller's nominal "*" set, and the
    per-unit scaling of the controller's coordinates (L, X, ω0), all in SI units."""
    return _core.parameter_sets()


# ---- studies ---------------------------------------------------------------------------------


def robustness_draw(draw: int, seed: int = DEFAULT_STUDY_SEED, spread: float = 0.2, sampled: bool = False):
    """The summary rows (a list of dicts) of robustness draw ``draw``: one plant with every
    physical parameter uniform within ±spread of Table 4.2, drawn from ``seed + draw`` (the
    draw is the same whichever others run, and wherever); step and sine under the thesis
    design (adaptive and γ = 0) and PID, continuous; with ``sampled`` also the robust design
    (continuous, and at 5 kHz with sensor noise), the modular design and PID at 5 kHz with sensor
    noise. The runs go one after the other in this thread."""
    draw = _integer("draw", draw, 0, _MAX_DRAWS - 1)
    seed, spread, sampled = _draw_settings(seed, spread, sampled)
    return _core.robustness_draw(draw, seed, spread, sampled)


def _draw_settings(seed, spread, sampled):
    seed = _integer("seed", seed, 0, _UINT64_MAX)
    spread = _real("spread", spread)
    if not 0.0 <= spread < 1.0:
        raise InvalidArgument("spread", f"spread: must be from 0 to below 1, got {spread:g}")
    if not isinstance(sampled, (bool, np.bool_)):
        raise InvalidArgument("sampled", f"sampled: must be True or False, got {sampled!r}")
    return seed, spread, bool(sampled)


def robustness(
    draws: int,
    seed: int = DEFAULT_STUDY_SEED,
    spread: float = 0.2,
    sampled: bool = False,
    jobs: Optional[int] = None,
    as_frame: bool = False,
):
    """The robustness study on this machine: draws 0 .. draws-1 (see robustness_draw) on
    ``jobs`` Python threads (all hardware threads by default), one table sorted by draw.
    ``backstep.distributed.robustness`` runs the same draws on a Dask cluster."""
    draws = _integer("draws", draws, 1, _MAX_DRAWS)
    jobs = _jobs(jobs)
    seed, spread, sampled = _draw_settings(seed, spread, sampled)
    if as_frame:
        _pandas()
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        per_draw = list(pool.map(lambda d: robustness_draw(d, seed, spread, sampled), range(draws)))
    rows = [row for draw_rows in per_draw for row in draw_rows]
    return _table(rows, as_frame)


def study(
    jobs: Optional[int] = None,
    draws: int = 0,
    seed: int = DEFAULT_STUDY_SEED,
    sampled: bool = False,
    long: bool = False,
    as_frame: bool = False,
):
    """The summary table of ``ehss_sim study`` (its summary.csv columns, metrics at full
    precision, None where the CSV leaves a field empty, no wall time): the design-parameter
    runs and baselines (16 runs); with ``draws`` > 0 also that many robustness draws (their
    rows carry ``draw`` and the plant's parameters); with ``sampled`` the sampled-data study
    (rates 1, 5, 20 kHz, or 1 to 100 kHz with ``long``). Runs go on ``jobs`` threads.
    Returns a dict of columns (lists), or a pandas DataFrame with ``as_frame``."""
    jobs = _jobs(jobs)
    draws = _integer("draws", draws, 0, _MAX_DRAWS)
    if as_frame:
        _pandas()
    rows = list(_core.design_study(jobs))
    if draws:
        robust = robustness(draws, seed=seed, jobs=jobs)
        rows += [dict(zip(robust, values)) for values in zip(*robust.values())]
    if sampled:
        rows += list(_core.sampled_study(bool(long), jobs))
    return _table(rows, as_frame)
