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
    "scenario_toml",
    "study",
    "robustness",
    "robustness_draw",
    "parameter_sets",
    "DEFAULT_GAINS",
    "DEFAULT_STUDY_SEED",
]

#: c1..c5 (1/s), the thesis' gains and ehss_sim's default (the library's).
DEFAULT_GAINS = tuple(float(c) for c in next(
    f["default"] for f in _core.scenario_fields() if f["keyword"] == "gains").split(","))
#: The seed of ``ehss_sim study``'s robustness draws.
DEFAULT_STUDY_SEED = 20261213

_UINT64_MAX = 2**64 - 1  # a study's seed (draws are seed + draw)
_MAX_ROWS_LIMIT = _core.MAX_ROWS_LIMIT
_MAX_SAMPLES_LIMIT = _core.MAX_SAMPLES_LIMIT
_DEFAULT_MAX_ROWS = _core.DEFAULT_MAX_ROWS
_DEFAULT_MAX_SAMPLES = _core.DEFAULT_MAX_SAMPLES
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


# The scenario fields a keyword sets, by keyword (the library's schema: ehss_sim's flags with '_').
_FIELDS = {f["keyword"]: f for f in _core.scenario_fields()}
# Keywords whose None means "the default" (the case's duration, continuous, no limit).
_NONE_IS_DEFAULT = ("duration", "sample_rate", "spool_limit")


def _field_value(field: Dict[str, Any], value):
    """`value` converted to what the library takes for `field`'s kind; its value is judged there."""
    name, kind = field["keyword"], field["kind"]
    if kind == "real":
        return _real(name, value)
    if kind == "reals":
        if isinstance(value, str):  # "100,100,50,50,50", as on the command line
            return value
        try:
            items = list(value)
        except TypeError:
            raise InvalidArgument(name, f"{name}: expected {field['size']} numbers, got {value!r}") from None
        return [_real(name, item) for item in items]
    if kind == "integer":
        return _integer(name, value, field["lo"], field["hi"])
    if kind == "boolean":
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        if isinstance(value, str) and value in ("on", "off"):
            return value == "on"
        raise InvalidArgument(name, f"{name}: must be True, False, 'on' or 'off', got {value!r}")
    if kind == "choice":
        if not isinstance(value, str):
            raise InvalidArgument(name, f"{name}: must be one of {', '.join(field['words'])}, got {value!r}")
        return value
    if isinstance(value, str):  # a selection: "x_L,P_L,x_v", "all", or the names
        return value
    if isinstance(value, Sequence) and all(isinstance(item, str) for item in value):
        return list(value)
    raise InvalidArgument(name, f"{name}: must be names or a comma-separated text, got {value!r}")


def _converted_fields(function: str, case, fields: Dict[str, Any]):
    """The (keyword, value) pairs of a call, each converted by its field's kind."""
    converted = []
    for keyword, value in [("case", case)] + list(fields.items()):
        field = _FIELDS.get(keyword)
        if field is None:
            raise InvalidArgument(keyword, f"{keyword}: is not an argument of {function} (the fields: "
                                           f"{', '.join(_FIELDS)})")
        if value is None and keyword in _NONE_IS_DEFAULT:
            continue
        converted.append((keyword, _field_value(field, value)))
    return converted


def scenario_toml(case: str = "step", **fields) -> str:
    """The scenario of these fields (the keywords of ``simulate``) as the commented scenario file
    ``ehss_sim --print-scenario`` writes: save it and run it with ``ehss_sim --scenario FILE``.
    Raises InvalidArgument naming the argument where ``simulate`` would."""
    options = _core.RunOptions()
    options.fields = _converted_fields("scenario_toml", case, fields)
    try:
        return _core.scenario_toml(options)
    except _core.OptionError as error:
        raise _option_error(error) from None


def _fields_doc() -> str:
    lines = []
    for keyword, field in _FIELDS.items():
        default = field["default"] if "default_sine" not in field else \
            f"step: {field['default']}, sine: {field['default_sine']}"
        flag = "--" + keyword.replace("_", "-")
        lines.append(f"      {keyword}: {field['help']} [{flag}; default {default}]")
    return "\n".join(lines)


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
    *,
    max_rows: int = _DEFAULT_MAX_ROWS,
    max_samples: int = _DEFAULT_MAX_SAMPLES,
    modes: bool = False,
    as_frame: bool = False,
    **fields,
) -> SimulationResult:
    """Simulate the EHSS closed loop, as ``ehss_sim`` does with the same options.

    Every keyword of a scenario field is ``ehss_sim``'s flag with '_' for '-', with the same
    default; a field not given keeps its default. The fields (from the library's schema):
{fields}
      max_rows: refuse a run that would give more rows  [--max-rows]
      max_samples: refuse a sampled run that would take more samples  [--max-samples]
      modes: also linearize the continuous loop every 10 ms (result.modes)  [--modes]
      as_frame: the trace (and modes) as pandas DataFrames instead of dicts of arrays
    ``duration``, ``sample_rate`` and ``spool_limit`` also take None: the default (the case's
    duration, the controller inside the ODE, no limit). Numbers are Python numbers, integers
    Python or NumPy integers; ``gains`` also takes "c1,c2,c3,c4,c5", ``sensors`` a list of
    names or "x_L,P_L,x_v" or "all", ``noise`` True / False or "on" / "off".

    Raises InvalidArgument (a ValueError) naming the argument where ``ehss_sim`` exits 2, and
    SimulationError with the simulated time and the reason where it exits 3.
    """
    options = _core.RunOptions()
    options.fields = _converted_fields("simulate", case, fields)
    options.max_rows = _integer("max_rows", max_rows, 1, _MAX_ROWS_LIMIT)
    options.max_samples = _integer("max_samples", max_samples, 1, _MAX_SAMPLES_LIMIT)
    if not isinstance(modes, (bool, np.bool_)):
        raise InvalidArgument("modes", f"modes: must be True or False, got {modes!r}")
    options.modes = bool(modes)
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


simulate.__doc__ = simulate.__doc__.replace("{fields}", _fields_doc())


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
        # The kernel may hand a process-directed SIGINT to any thread, and one taken by another
        # thread does not wake a blocked join: waking every 0.1 s lets its handler run promptly.
        while worker.is_alive():
            worker.join(0.1)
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
