#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The whole test suite from a fresh clone: installs packages, builds in build/, runs ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
# shellcheck disable=SC2086
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo ${LABELPOSE_CMAKE_ARGS:-}
cmake --build build -j2
cd build && ctest --output-on-failure -j2
