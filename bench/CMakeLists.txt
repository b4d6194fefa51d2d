# SPDX-License-Identifier: Apache-2.0
# Benchmark programs: they print figures (accuracy, speed) and assert nothing. Results go into
# docs/performance.md. Each bench_<name>.cpp is one program.
