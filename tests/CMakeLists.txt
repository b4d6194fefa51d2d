# SPDX-License-Identifier: Apache-2.0
# The test suite. tests/<module>/ mirrors the module it tests; tests/integration/ runs the daemon
# end to end; tests/support/ holds the scene renderer shared with bench/.
find_package(Catch2 REQUIRED)
include(Catch)

# labelpose_test_dir(<dir> LIBS ... [LABELS <label>]): one Catch2 executable labelpose_tests_<dir>
# from every .cpp in tests/<dir>/, each TEST_CASE a ctest test.
function(labelpose_test_dir dir)
  cmake_parse_arguments(ARG "" "" "LIBS;LABELS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  if(NOT sources)
    return()
  endif()
  set(exe labelpose_tests_${dir})
  add_executable(${exe} ${sources})
  target_link_libraries(${exe} PRIVATE Catch2::Catch2WithMain labelpose_test_support ${ARG_LIBS})
  target_compile_definitions(${exe} PRIVATE
    LABELPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LABELPOSE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    LABELPOSE_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  # Catch2 v2 is one large header: precompiled once per build with OpenCV's
  # (cmake/LabelposePch.cmake), or once per test program where that is off.
  if(TARGET labelpose_pch_tests)
    target_precompile_headers(${exe} REUSE_FROM labelpose_pch_tests)
  else()
    target_precompile_headers(${exe} PRIVATE <catch2/catch.hpp>)
  endif()
  labelpose_set_options(${exe})
  # One label per test: catch_discover_tests splits a list value into separate property names, so
  # "drivers;threads" would silently drop 'threads'. Test names carry the folder ("drivers: ..."),
  # so `ctest -R '^drivers:'` selects by module; `ctest -L threads` selects what CI sanitizes.
  if(ARG_LABELS)
    set(label ${ARG_LABELS})
  else()
    set(label ${dir})
  endif()
  catch_discover_tests(${exe} TEST_PREFIX "${dir}: " WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                       PROPERTIES LABELS ${label} TIMEOUT 600)
endfunction()

add_subdirectory(support)
labelpose_test_dir(pipeline LIBS labelpose_pipeline)
labelpose_test_dir(drivers LIBS labelpose_drivers PNG::PNG LABELS threads)
labelpose_test_dir(protocol LIBS labelpose_protocol LABELS threads)
labelpose_test_dir(config LIBS labelpose_config)
labelpose_test_dir(tools LIBS labelpose_tools)
add_subdirectory(fuzz)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/integration/CMakeLists.txt)
  add_subdirectory(integration)
endif()
