#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The README's first command: install the Debian packages, build, and run the main job on the shipped
# sample data (labelposed on the files driver, answered by the PLC stand-in `labelpose trigger`).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
# Ninja for a new build tree (docs/reliability.md, "CI time"); an existing tree keeps its generator.
export CMAKE_GENERATOR=${CMAKE_GENERATOR:-Ninja}
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)"
exec ./tools/demo.sh
