"""The GIL is released while a simulation runs: Python threads run beside it."""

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


def interrupted_run_seconds(send_sigint):
    """Wall time of a minute-long simulation that send_sigint interrupts after 0.3 s, which
    must raise KeyboardInterrupt."""
    fired = []

    def send():
        fired.append(time.perf_counter() - started)
        send_sigint()

    # What Ctrl-C does in an interactive process. A process started in the background by a
    # non-interactive shell (`cmd &`, nohup) inherits SIGINT ignored, and Python then installs
    # no handler of its own: Ctrl-C is meant to do nothing there.
    previous_handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, send)
    started = time.perf_counter()
    try:
        timer.start()
        try:
            ehss.simulate(case="sine", duration=1000.0, output_step=0.01)
        except KeyboardInterrupt:
            pass
        else:
            blocked = sorted(signal.pthread_sigmask(signal.SIG_BLOCK, []))
            pytest.fail(f"the run ended after {time.perf_counter() - started:.1f} s without KeyboardInterrupt; "
                        f"the timer fired at {fired} s; signals blocked in the main thread: {blocked}")
        timer.join()
    finally:
        signal.signal(signal.SIGINT, previous_handler)
    return time.perf_counter() - started


def test_ctrl_c_stops_a_running_simulation_at_once():
    # SIGINT is what Ctrl-C and a notebook's interrupt send, to the process.
    assert interrupted_run_seconds(lambda: os.kill(os.getpid(), signal.SIGINT)) < 10
    # The package still works afterwards.
    assert ehss.simulate(duration=0.01).metrics["rows"] == 11


def test_ctrl_c_taken_by_another_thread_stops_the_run_at_once():
    # A process-directed SIGINT may land on any thread (here, the timer's own); the handler then
    # runs in the main thread only when that thread wakes, so a blocked wait would hold it
    # until the whole run had ended.
    assert interrupted_run_seconds(lambda: signal.pthread_kill(threading.get_ident(), signal.SIGINT)) < 10
