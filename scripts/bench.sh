#!/usr/bin/env bash
# The benchmarks: installs what they need (Google Benchmark, CasADi for the generated peer),
# builds backstep_bench in build-bench/ (Release), checks the peer against our controllers
# (test_casadi_peer), runs the benchmarks and prints a Markdown summary.
# Results: results/benchmarks.json (Google Benchmark JSON) and results/benchmarks.md.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh --bench
cmake -S . -B build-bench -G Ninja -DCMAKE_BUILD_TYPE=Release -DBACKSTEP_BUILD_BENCHMARKS=ON
cmake --build build-bench -j "$(nproc)" --target backstep_bench test_casadi_peer
# The peer must compute what ours computes before its speed means anything.
ctest --test-dir build-bench --output-on-failure -R CasadiPeer
mkdir -p results
# 5 repetitions (the simulations: 5 of 2 runs each), those of all benchmarks interleaved at
# random so that machine noise does not favour one side of a ratio; summarize.py reports the
# fastest repetition of each (all of them are in the JSON file).
./build-bench/bench/backstep_bench \
  --benchmark_out=results/benchmarks.json --benchmark_out_format=json \
  --benchmark_repetitions=5 --benchmark_display_aggregates_only=true \
  --benchmark_enable_random_interleaving=true
python3 bench/summarize.py results/benchmarks.json | tee results/benchmarks.md
