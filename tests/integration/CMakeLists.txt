# SPDX-License-Identifier: Apache-2.0
# End-to-end tests of labelposed (a child process on 127.0.0.1) and checks of its systemd unit.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(labelpose_tests_integration ${sources})
target_link_libraries(labelpose_tests_integration PRIVATE Catch2::Catch2WithMain
                      labelpose_test_support labelpose_pipeline labelpose_protocol
                      PkgConfig::MODBUS ${OpenCV_LIBS})
# The status page tests fetch over HTTP with the library the daemon serves with (server/).
target_link_libraries(labelpose_tests_integration PRIVATE PkgConfig::HTTPLIB)
target_compile_definitions(labelpose_tests_integration PRIVATE
  LABELPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  LABELPOSED_PATH="$<TARGET_FILE:labelposed>"
  LABELPOSE_CLI_PATH="$<TARGET_FILE:labelpose>")
if(TARGET labelpose_pch_tests)  # Catch2's and OpenCV's headers precompiled (cmake/LabelposePch.cmake)
  target_precompile_headers(labelpose_tests_integration REUSE_FROM labelpose_pch_tests)
endif()
labelpose_set_options(labelpose_tests_integration)
add_dependencies(labelpose_tests_integration labelposed labelpose)
# Label `threads` (one label only: catch_discover_tests splits a list): CI runs these under ASan
# and TSan, with the daemon built with the same sanitizer.
catch_discover_tests(labelpose_tests_integration TEST_PREFIX "integration: "
                     WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                     PROPERTIES LABELS threads TIMEOUT 600)

set(unit ${PROJECT_SOURCE_DIR}/systemd/labelposed.service)
set(check ${CMAKE_CURRENT_SOURCE_DIR}/check_systemd_unit.sh)
add_test(NAME "integration: systemd-analyze verify labelposed.service"
         COMMAND ${check} verify ${unit} $<TARGET_FILE:labelposed>)
add_test(NAME "integration: systemd-analyze security --offline=true <= 2.0"
         COMMAND ${check} security ${unit} $<TARGET_FILE:labelposed>)
# The drop-in for port 502 (systemd/labelposed-port502.conf) merged into the unit: still verified,
# still <= 2.0, and still an unprivileged user.
set(dropin ${PROJECT_SOURCE_DIR}/systemd/labelposed-port502.conf)
add_test(NAME "integration: systemd-analyze verify labelposed.service + port502 drop-in"
         COMMAND ${check} verify ${unit} $<TARGET_FILE:labelposed> ${dropin})
add_test(NAME "integration: systemd-analyze security <= 2.0 with the port502 drop-in"
         COMMAND ${check} security ${unit} $<TARGET_FILE:labelposed> ${dropin})
add_test(NAME "integration: labelposed.service runs unprivileged without capabilities"
         COMMAND ${check} privileges ${unit} $<TARGET_FILE:labelposed>)
add_test(NAME "integration: the port502 drop-in adds only CAP_NET_BIND_SERVICE"
         COMMAND ${check} privileges ${unit} $<TARGET_FILE:labelposed> ${dropin})
set_tests_properties("integration: systemd-analyze verify labelposed.service"
                     "integration: systemd-analyze security --offline=true <= 2.0"
                     "integration: systemd-analyze verify labelposed.service + port502 drop-in"
                     "integration: systemd-analyze security <= 2.0 with the port502 drop-in"
                     "integration: labelposed.service runs unprivileged without capabilities"
                     "integration: the port502 drop-in adds only CAP_NET_BIND_SERVICE"
                     PROPERTIES LABELS "integration;systemd" TIMEOUT 60)
