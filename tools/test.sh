#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The whole test suite from a fresh clone: installs packages, builds in build/, runs ctest.
# CI runs this same command in sanitizer builds: LABELPOSE_CMAKE_ARGS adds CMake options
# (e.g. "-DLABELPOSE_SANITIZE=address") and LABELPOSE_BUILD_DIR builds elsewhere than build/,
# so build/bin keeps the plain binaries the README and tools/quickstart.sh use; LABELPOSE_CTEST_ARGS
# adds ctest options (e.g. a label to leave out).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
dir=${LABELPOSE_BUILD_DIR:-build}
# Ninja for a new build tree: it compiles a program's files while the libraries it links are still
# being built, which the unity batches need to keep both cores busy (docs/reliability.md, "CI
# time"). An existing tree keeps the generator it was made with.
export CMAKE_GENERATOR=${CMAKE_GENERATOR:-Ninja}
# shellcheck disable=SC2086
cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo ${LABELPOSE_CMAKE_ARGS:-}
cmake --build "$dir" -j2
# Used only by sanitizer builds. Leaks are not checked (GLib and Aravis keep global caches);
# GLib/Aravis synchronise through raw futexes TSan cannot see: tests/tsan.supp names those frames.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/tsan.supp}
# shellcheck disable=SC2086
cd "$dir" && ctest --output-on-failure -j2 --timeout 900 ${LABELPOSE_CTEST_ARGS:-}
