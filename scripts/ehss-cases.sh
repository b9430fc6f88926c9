#!/usr/bin/env bash
# The main job: installs the dependencies, builds ehss_sim and runs the thesis' two cases
# (0.1 m filtered step over 2 s, 0.1 sin t m over 10 s), leaving CSV traces and PNG plots in
# results/ (or the folder given as the first argument).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results}"
bash scripts/build.sh ehss_sim
mkdir -p "$out"
for case in step sine; do
  ./build/apps/ehss_sim/ehss_sim --case "$case" --out "$out/ehss_$case.csv"
done
python3 tools/plot_trace.py "$out/ehss_step.csv" --title "Step 0.1 m"
python3 tools/plot_trace.py "$out/ehss_sine.csv" --title "Sine 0.1 sin(t) m"
echo "ehss-cases: traces and plots in $out/"
