#!/usr/bin/env bash
# The whole test suite from a fresh clone: install the Debian packages, configure, build, ctest.
# Usage: scripts/test.sh [extra cmake args]   (BUILD_DIR=build by default)
# Then a fuzz smoke run: every libFuzzer target for FUZZ_SMOKE_SECONDS (default 15; 0 skips it).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
./scripts/install_deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build "$BUILD_DIR" -j "$JOBS"
# libgomp's spin count as the long-running commands set it themselves (core/thread_wait.h): ctest
# runs $JOBS tests at once, and the in-process tests do not restart.
if [ -z "${OMP_WAIT_POLICY:-}" ] && [ -z "${GOMP_SPINCOUNT:-}" ]; then export GOMP_SPINCOUNT=3000; fi
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$JOBS"
if [ "${FUZZ_SMOKE_SECONDS:-15}" != 0 ]; then
  ./scripts/fuzz.sh "${FUZZ_SMOKE_SECONDS:-15}"
fi
