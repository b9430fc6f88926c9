#!/usr/bin/env bash
# Installs the dependencies, builds everything in build/ and runs the whole test suite: ctest,
# then the Python package (installed with pip) and the FMUs (in FMPy) under pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j "$(nproc)"

# pip packages the extension module that build.sh built: scikit-build-core configures build/ with
# the options build.sh gave it (the tests and ehss_sim stay on), so nothing is compiled again.
# The build requirements come from install-deps.sh.
CMAKE_BUILD_PARALLEL_LEVEL="$(nproc)" python3 -m pip install --quiet --no-build-isolation \
  -Cbuild-dir=build -Ccmake.define.BACKSTEP_BUILD_TESTS=ON -Ccmake.define.BACKSTEP_BUILD_APPS=ON .
BACKSTEP_EHSS_SIM="$PWD/build/apps/ehss_sim/ehss_sim" BACKSTEP_FMU_DIR="$PWD/build/fmi" \
  python3 -m pytest -q python/tests fmi/tests
