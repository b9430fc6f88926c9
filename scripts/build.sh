#!/usr/bin/env bash
# Installs the dependencies and builds the given targets (all by default) in build/ (Release):
# the library, ehss_sim, the tests, the examples, the FMUs (build/fmi/) and the Python module (for the interpreter
# python3 names, so that pip in scripts/test.sh packages this build instead of compiling its own).
# The benchmarks have their own build (scripts/bench.sh, build-bench/), so the test command does
# not compile them.
#   scripts/build.sh [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DBACKSTEP_BUILD_BENCHMARKS=OFF \
  -DBACKSTEP_BUILD_FMUS=ON -DBACKSTEP_BUILD_PYTHON=ON -DPython_EXECUTABLE="$(python3 -c 'import sys; print(sys.executable)')" \
  -Dpybind11_DIR="$(python3 -m pybind11 --cmakedir)"
if [ $# -eq 0 ]; then
  cmake --build build -j "$(nproc)"
else
  cmake --build build -j "$(nproc)" --target "$@"
fi
