#!/usr/bin/env bash
# Installs the dependencies, builds everything in build/ and runs the whole test suite: ctest,
# then the Python package (built in build-python/, installed with pip) under pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j "$(nproc)"

# The build requirements come from install-deps.sh; build-python/ keeps the build between runs.
CMAKE_BUILD_PARALLEL_LEVEL="$(nproc)" python3 -m pip install --quiet --no-build-isolation \
  -Cbuild-dir=build-python .
BACKSTEP_EHSS_SIM="$PWD/build/apps/ehss_sim/ehss_sim" python3 -m pytest -q python/tests
