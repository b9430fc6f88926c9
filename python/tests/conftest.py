"""Shared fixtures: the ehss_sim binary the Python results are compared with."""

import os
import pathlib
import subprocess

import pytest

REPOSITORY = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def ehss_sim():
    """Runs ehss_sim (BACKSTEP_EHSS_SIM, or build/apps/ehss_sim/ehss_sim of this repository,
    which scripts/test.sh builds) in a folder; returns (exit status, stderr), or (exit status,
    stdout) with stdout=True."""
    path = pathlib.Path(os.environ.get("BACKSTEP_EHSS_SIM", REPOSITORY / "build/apps/ehss_sim/ehss_sim"))
    if not path.is_file() or not os.access(path, os.X_OK):
        pytest.fail(f"ehss_sim not found at {path}: build it (bash scripts/build.sh ehss_sim) "
                    "or set BACKSTEP_EHSS_SIM to its path")

    def run(arguments, folder, stdout=False):
        completed = subprocess.run([str(path), *arguments], cwd=folder, capture_output=True, text=True,
                                   timeout=600, stdin=subprocess.DEVNULL)
        return completed.returncode, completed.stdout if stdout else completed.stderr

    return run
