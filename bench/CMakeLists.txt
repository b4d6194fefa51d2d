# SPDX-License-Identifier: Apache-2.0
# Benchmark programs: they print figures (accuracy, speed) and assert nothing. Results go into
# docs/performance.md. Each bench_<name>.cpp is one program.

# The scene renderer benchmark and the scene writer (renderer helper). They need tests/support.
if(TARGET labelpose_test_support)
  foreach(program bench_pipeline render_scenes)
    add_executable(${program} ${program}.cpp)
    target_link_libraries(${program} PRIVATE labelpose_test_support labelpose_pipeline
                          labelpose_config)
    labelpose_set_options(${program})
  endforeach()
endif()

# Grab benchmark over two loopback GigE fake cameras (drivers helper). Needs root for its netns.
add_executable(bench_grab bench_grab.cpp)
target_link_libraries(bench_grab PRIVATE labelpose_drivers)
target_include_directories(bench_grab PRIVATE ${PROJECT_SOURCE_DIR}/tests/drivers)
labelpose_set_options(bench_grab)

# Modbus handshake latency over loopback with an instant fake daemon (Modbus helper).
add_executable(bench_modbus bench_modbus.cpp)
target_link_libraries(bench_modbus PRIVATE labelpose_protocol)
target_include_directories(bench_modbus PRIVATE ${PROJECT_SOURCE_DIR}/tests/protocol)
labelpose_set_options(bench_modbus)

# labelposed trigger-to-done_id latency over loopback and RSS after N requests (daemon helper).
if(TARGET labelpose_test_support)
  add_executable(bench_daemon bench_daemon.cpp)
  target_link_libraries(bench_daemon PRIVATE labelpose_test_support labelpose_pipeline
                        labelpose_protocol PkgConfig::MODBUS)
  target_compile_definitions(bench_daemon PRIVATE LABELPOSED_PATH="$<TARGET_FILE:labelposed>")
  add_dependencies(bench_daemon labelposed)
  labelpose_set_options(bench_daemon)
endif()

# Issue 7's load test and issue 8's status-page load benchmark: the real labelposed, driven
# through the integration harness (scenes on disk, a notify socket, libmodbus PLC clients).
if(TARGET labelpose_test_support)
  foreach(program bench_load bench_status_load)
    add_executable(${program} ${program}.cpp
                   ${PROJECT_SOURCE_DIR}/tests/integration/daemon_harness.cpp)
    target_link_libraries(${program} PRIVATE labelpose_test_support labelpose_pipeline
                          labelpose_protocol PkgConfig::MODBUS Threads::Threads)
    target_compile_definitions(${program} PRIVATE LABELPOSED_PATH="$<TARGET_FILE:labelposed>")
    add_dependencies(${program} labelposed)
    labelpose_set_options(${program})
  endforeach()
  target_link_libraries(bench_status_load PRIVATE PkgConfig::HTTPLIB)
  # The CI run of the load test: 60 s of load (about 70 s in all). Its checks are correctness
  # checks (pairings, lost requests, RSS growth); no timing is asserted. Under a sanitizer the
  # allocator's quarantine and shadow memory grow RSS by design, so growth is reported only.
  if(LABELPOSE_BUILD_TESTS)
    set(_load_args --seconds 60)
    if(LABELPOSE_SANITIZE)
      list(APPEND _load_args --max-rss-growth 1000)
    endif()
    add_test(NAME "reliability: load test, 64 status pollers at 10 Hz + LOCATE/SELECT for 60 s"
             COMMAND bench_load ${_load_args})
    set_tests_properties("reliability: load test, 64 status pollers at 10 Hz + LOCATE/SELECT for 60 s"
                         PROPERTIES LABELS "reliability;threads" TIMEOUT 400)
  endif()
endif()
