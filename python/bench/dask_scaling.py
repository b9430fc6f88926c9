"""Wall time of the robustness draws: in process (1 and 2 threads) and on a LocalCluster of 1
and 2 single-threaded worker processes (cluster start-up timed apart).

    python3 python/bench/dask_scaling.py [--draws 16] [--sampled]
"""

import argparse
import time

from dask.distributed import Client, LocalCluster

from backstep import distributed, ehss


def timed(function):
    started = time.perf_counter()
    function()
    return time.perf_counter() - started


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--draws", type=int, default=16)
    parser.add_argument("--sampled", action="store_true", help="also the 5 kHz sampled runs of each draw")
    args = parser.parse_args()
    runs = args.draws * (10 if args.sampled else 6)
    print(f"{args.draws} draws ({runs} runs), sampled={args.sampled}")
    for jobs in (1, 2):
        seconds = timed(lambda: ehss.robustness(args.draws, sampled=args.sampled, jobs=jobs))
        print(f"in process, {jobs} thread(s): {seconds:.2f} s")
    for workers in (1, 2):
        started = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            with Client(cluster) as client:
                startup = time.perf_counter() - started
                seconds = timed(lambda: distributed.robustness(args.draws, client, sampled=args.sampled, out=None))
        print(f"LocalCluster, {workers} worker(s): {seconds:.2f} s (+ {startup:.2f} s cluster start-up)")


if __name__ == "__main__":
    main()
