#!/usr/bin/env bash
# Builds the API reference of the public headers (include/backstep/) with Doxygen into
# build/docs/html; any Doxygen warning fails it (docs/Doxyfile: WARN_AS_ERROR).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v doxygen >/dev/null || bash scripts/install-deps.sh
export BACKSTEP_DOCS_DIR=build/docs
mkdir -p "$BACKSTEP_DOCS_DIR"
doxygen docs/Doxyfile
echo "docs: build/docs/html/index.html"
