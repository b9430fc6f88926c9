#!/usr/bin/env bash
# Regenerates every table and figure of docs/results.md and docs/sampled-data.md: the design study
# (c, γ), the baselines, the robustness study (100 perturbed plants) and example (2.66), into
# results/study/ (or the folder given as the first argument).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results/study}"
bash scripts/build.sh ehss_sim
./build/apps/ehss_sim/ehss_sim study --out "$out" --jobs "$(nproc)"
python3 tools/plot_study.py "$out"
echo "study: tables (summary.md, robustness.md) and figures in $out/"
