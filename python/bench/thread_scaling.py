"""Wall time of two simulations on two Python threads at once over the same two one after the
other (the GIL is released during a run, so on two free cores this approaches 0.5). A
measurement, not a test: the ratio depends on how many cores are free. For reference it prints
the same ratio for hashing 200 MB with hashlib, which releases the GIL too.

    python3 python/bench/thread_scaling.py [--tries 5] [--duration 1.0]
"""

import argparse
import hashlib
import threading
import time

from backstep import ehss


def pair_ratio(function):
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
    return (time.perf_counter() - started) / serial, serial


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=5)
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time of each step run, s")
    args = parser.parse_args()
    data = b"x" * 200_000_000
    for attempt in range(args.tries):
        ratio, serial = pair_ratio(lambda: ehss.simulate(case="step", duration=args.duration))
        reference, _ = pair_ratio(lambda: hashlib.sha256(data).digest())
        print(f"try {attempt + 1}: simulate two at once / serial = {ratio:.2f} (serial {serial:.2f} s); "
              f"sha256 reference {reference:.2f}")


if __name__ == "__main__":
    main()
