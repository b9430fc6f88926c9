"""The GIL is released while a simulation runs: Python threads run beside it."""

import hashlib
import os
import signal
import threading
import time

import pytest

from backstep import ehss

# Long enough to measure (about 0.5 s of CPU each on the 2-core CI machine), short for CI.
RUN = {"case": "step", "duration": 1.0}


def test_python_code_runs_while_a_simulation_runs_in_another_thread():
    # With the GIL held for the run, this loop would stop for the whole run: its longest pause
    # would be the run's length.
    result = {}
    worker = threading.Thread(target=lambda: result.setdefault("run", ehss.simulate(**RUN)))
    worker.start()
    started = last = time.perf_counter()
    longest_pause = 0.0
    while worker.is_alive():
        now = time.perf_counter()
        longest_pause = max(longest_pause, now - last)
        last = now
    elapsed = time.perf_counter() - started
    worker.join()
    assert result["run"].metrics["rows"] == 1001
    assert elapsed > 0.2
    assert longest_pause < elapsed / 3, f"the loop paused {longest_pause:.3f} s of {elapsed:.3f} s"


def pair_ratio(function):
    """Wall time of two calls on two threads at once over the two one after the other."""
    started = time.perf_counter()
    function()
    function()
    serial = time.perf_counter() - started
    threads = [threading.Thread(target=function) for _ in range(2)]
    started = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return (time.perf_counter() - started) / serial


def test_two_threads_simulating_at_once_are_faster_than_one_after_the_other():
    # Needs a second core free: the machine is shared, so up to five tries. When every try
    # fails, the message gives the same ratio for hashing 200 MB (hashlib releases the GIL
    # too): near 1 it says that no second core was free, not that the GIL was held.
    ratios = []
    for _ in range(5):
        ratios.append(pair_ratio(lambda: ehss.simulate(**RUN)))
        if ratios[-1] < 0.85:
            return
    data = b"x" * 200_000_000
    reference = pair_ratio(lambda: hashlib.sha256(data).digest())
    raise AssertionError(f"two threads / serial wall time: {[round(r, 2) for r in ratios]}; "
                         f"the same for sha256 of 200 MB: {reference:.2f}")


def test_ctrl_c_stops_a_running_simulation_at_once():
    # About a minute of simulation; SIGINT (what Ctrl-C and a notebook's interrupt send) after 0.3 s.
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    started = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        ehss.simulate(case="sine", duration=1000.0, output_step=0.01)
    timer.join()
    assert time.perf_counter() - started < 10
    # The package still works afterwards.
    assert ehss.simulate(duration=0.01).metrics["rows"] == 11
