# SPDX-License-Identifier: Apache-2.0
# Precompiled headers (GCC builds): OpenCV's headers reach nearly every file of ours through the
# pipeline's headers, and Catch2's single header every test file; parsing them cost about 2 s of
# CPU per file. Two producer targets build them once per build tree (one for our libraries and
# programs, one adding Catch2 for the test programs) and every other target reuses theirs, so the
# flags are the same by construction (labelpose_build_options). GCC rejects a PCH whose flags do
# not match, and CMake adds -Winvalid-pch, which -Werror makes an error instead of a silent slowdown.
# A side effect to know: every file sees these headers, so a missing #include of OpenCV is not
# caught by the build; clang builds (the fuzz build) use no PCH and still catch it.
option(LABELPOSE_PCH "Precompile OpenCV's and Catch2's headers once per build (GCC only)" ON)
if(NOT LABELPOSE_PCH OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  return()
endif()
# GCC refuses a PCH when _REENTRANT differs, and -pthread (defines it) comes with GLib's flags to
# the targets using Aravis only: every target of ours compiles with it.
target_compile_options(labelpose_build_options INTERFACE -pthread)
set(_labelpose_pch_headers <opencv2/core.hpp> <opencv2/imgproc.hpp> <opencv2/calib3d.hpp>)
add_library(labelpose_pch OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
target_include_directories(labelpose_pch SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(labelpose_pch PRIVATE labelpose_build_options)
target_precompile_headers(labelpose_pch PRIVATE ${_labelpose_pch_headers})
if(LABELPOSE_BUILD_TESTS)
  find_package(Catch2 REQUIRED)
  add_library(labelpose_pch_tests OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
  target_include_directories(labelpose_pch_tests SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(labelpose_pch_tests PRIVATE labelpose_build_options Catch2::Catch2)
  target_precompile_headers(labelpose_pch_tests PRIVATE ${_labelpose_pch_headers}
                            <catch2/catch.hpp>)
endif()
