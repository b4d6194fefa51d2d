# SPDX-License-Identifier: Apache-2.0
# Benchmark programs: they print figures (accuracy, speed) and assert nothing. Results go into
# docs/performance.md. Each bench_<name>.cpp is one program.

# Grab benchmark over two loopback GigE fake cameras (drivers helper). Needs root for its netns.
add_executable(bench_grab bench_grab.cpp)
target_link_libraries(bench_grab PRIVATE labelpose_drivers)
target_include_directories(bench_grab PRIVATE ${PROJECT_SOURCE_DIR}/tests/drivers)
labelpose_set_options(bench_grab)
