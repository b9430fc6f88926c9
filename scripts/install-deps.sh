#!/usr/bin/env bash
# Installs what building, testing and plotting need on Debian 12 (or later): Debian packages
# through apt-get (only when one is missing) and the Python packages through pip.
#   scripts/install-deps.sh            build + test + plots + the Python package's build and tests
#   scripts/install-deps.sh --bench    also Google Benchmark's peer, CasADi
set -euo pipefail

packages=(cmake ninja-build g++ pkg-config libeigen3-dev libsundials-dev libgtest-dev libcli11-dev libbenchmark-dev
          libtomlplusplus-dev doxygen)
# The Python extension needs the interpreter's headers: Debian's python3 has them in python3-dev
# (a pyenv or other self-built python3 ships its own).
if command -v python3 >/dev/null 2>&1 &&
   ! python3 -c 'import os, sysconfig; raise SystemExit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))'; then
  packages+=(python3-dev)
fi
missing=()
for package in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

python_packages=(numpy matplotlib)
[ "${1:-}" = "--bench" ] && python_packages+=(casadi)
for module in "${python_packages[@]}"; do
  python3 -c "import $module" 2>/dev/null && continue
  if python3 -m pip --version >/dev/null 2>&1; then
    python3 -m pip install --quiet "$module"
  elif [ "$module" != casadi ]; then
    # Debian's own python3 without pip: its packaged numpy and matplotlib.
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "python3-$module"
  else
    echo "install-deps: pip is needed for casadi (the benchmarks' peer)" >&2
    exit 1
  fi
done

# The Python package (pip install --no-build-isolation . in scripts/test.sh: these are its build
# requirements; the extension is built in build/ by scripts/build.sh) and its tests, and FMPy (the
# FMI headers the FMUs are built with, and the tests' host of them): import name, then what pip
# installs.
python_build_packages=("pybind11 pybind11>=2.12" "scikit_build_core scikit-build-core>=0.10"
                       "distributed dask[distributed]" "pyarrow pyarrow" "pandas pandas" "pytest pytest"
                       "fmpy fmpy")
wanted=()
for entry in "${python_build_packages[@]}"; do
  python3 -c "import ${entry%% *}" 2>/dev/null || wanted+=("${entry#* }")
done
if [ ${#wanted[@]} -gt 0 ]; then
  if ! python3 -m pip --version >/dev/null 2>&1; then
    echo "install-deps: pip is needed for the Python package's build and tests (${wanted[*]})" >&2
    exit 1
  fi
  python3 -m pip install --quiet "${wanted[@]}"
fi
