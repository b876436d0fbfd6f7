#!/usr/bin/env bash
# The whole test suite from a fresh Debian 12 machine: dependencies, configure, build, ctest.
# Exits non-zero on any failure. BUILD_DIR overrides the build folder (default build/).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
# Chromium for the browser tests; without it they are skipped (and say so), not failed.
scripts/install-deps.sh browser ||
  echo "run-tests.sh: Chromium could not be installed; the browser tests will be skipped" >&2

build_dir=${BUILD_DIR:-build}
jobs=$(nproc)
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPATROL_WERROR=ON
cmake --build "$build_dir" -j "$jobs"
ctest --test-dir "$build_dir" --output-on-failure -j "$jobs" --timeout 300
