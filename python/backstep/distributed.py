"""Robustness studies on a Dask cluster (dask.distributed).

Each draw is one task: its plant comes from ``seed + draw`` alone, so a worker anywhere runs
it and gets the same rows. The results stream back as they complete and are written as one
table sorted by draw: the same draws give the same table whatever the number of workers.
Needs ``dask[distributed]``, ``pyarrow`` and ``pandas`` (``pip install .[distributed]``).
"""

from __future__ import annotations

import os
from typing import Callable, Optional

from . import ehss
from ._errors import InvalidArgument

__all__ = ["robustness", "table_schema"]


def _run_draw(draw: int, seed: int, spread: float, sampled: bool):
    # On the worker: backstep must be installed there (the same version as the client's).
    from backstep import ehss as worker_ehss

    return draw, worker_ehss.robustness_draw(draw, seed, spread, sampled)


def table_schema():
    """The Arrow schema of the robustness table (the columns of ``ehss_sim study``'s
    robustness.csv without wall_s, with ``draw`` and the plant's parameters ``plant_<name>``)."""
    import pyarrow as pa

    text, real = pa.string(), pa.float64()
    fields = [
        ("draw", pa.int64()), ("case", text), ("design", text), ("controller", text), ("c", text),
        ("gamma", real), ("sample_rate_hz", real), ("noise", pa.bool_()), ("max_abs_e", real),
        ("rms_e", real), ("rms_e_after_2s", real), ("final_abs_e", real), ("settling_time", real),
        ("peak_abs_u", real), ("peak_abs_PL", real), ("steps", pa.int64()), ("group", text),
        ("run", text), ("status", text), ("diverged_at_s", real), ("failure", text),
    ]
    fields += [("plant_" + name, real) for name in ehss.parameter_sets()["table_4_2"]]
    return pa.schema(fields)


def _write(table, out: str) -> None:
    """Replaces ``out`` (Parquet, or CSV when it ends in .csv) only when the table is written."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    temporary = f"{out}.tmp.{os.getpid()}"
    try:
        if out.endswith(".csv"):
            pacsv.write_csv(table, temporary)
        else:
            pq.write_table(table, temporary)
        os.replace(temporary, out)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


def robustness(
    draws: int,
    client=None,
    *,
    seed: int = ehss.DEFAULT_STUDY_SEED,
    spread: float = 0.2,
    sampled: bool = False,
    out: Optional[str] = "robustness.parquet",
    n_workers: int = 2,
    on_draw: Optional[Callable[[int, int, int], None]] = None,
):
    """Runs robustness draws 0 .. draws-1 (see ``backstep.ehss.robustness_draw``) on a Dask
    cluster and returns the table as a pandas DataFrame, one row per run, sorted by draw.

    client: a ``dask.distributed.Client`` (any cluster: LocalCluster, dask-jobqueue,
      Kubernetes...); None starts a LocalCluster of ``n_workers`` single-threaded worker
      processes for this call and closes it afterwards.
    out: where the table goes, Parquet, or CSV when the name ends in .csv (written only when
      every draw is done; the file is replaced atomically); None: not written.
    on_draw(draw, done, total): called on the client as each draw's result arrives.

    Raises InvalidArgument for a bad argument before anything runs; a draw whose task fails
    (a worker lost, backstep missing there) raises its error, with the other tasks cancelled.
    A run that diverges is a row with status "failed", not an error.
    """
    draws = ehss._integer("draws", draws, 1, ehss._MAX_DRAWS)
    seed, spread, sampled = ehss._draw_settings(seed, spread, sampled)
    n_workers = ehss._integer("n_workers", n_workers, 1, ehss._MAX_JOBS)
    if out is not None:
        if not isinstance(out, (str, os.PathLike)):
            raise InvalidArgument("out", f"out: must be a file name or None, got {out!r}")
        out = os.fspath(out)
        folder = os.path.dirname(os.path.abspath(out))
        if not os.path.isdir(folder):
            raise InvalidArgument("out", f"out: folder '{folder}' does not exist")
        if not os.access(folder, os.W_OK):
            raise InvalidArgument("out", f"out: folder '{folder}' is not writable")
        if os.path.isdir(out):
            raise InvalidArgument("out", f"out: '{out}' is a folder")

    import pyarrow as pa
    from dask.distributed import Client, LocalCluster, as_completed

    own_cluster = client is None
    if own_cluster:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futures = client.map(_run_draw, range(draws), seed=seed, spread=spread, sampled=sampled,
                             key=[f"backstep-robustness-{seed}-{spread}-{sampled}-{d}" for d in range(draws)])
        per_draw = {}
        try:
            for done, (_, (draw, rows)) in enumerate(as_completed(futures, with_results=True), start=1):
                per_draw[draw] = rows
                if on_draw is not None:
                    on_draw(draw, done, draws)
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        if own_cluster:
            client.close()
            cluster.close()

    rows = [row for draw in range(draws) for row in per_draw[draw]]
    table = pa.Table.from_pylist(rows, schema=table_schema())
    if out is not None:
        _write(table, out)
    return table.to_pandas()
