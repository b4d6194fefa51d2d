# SPDX-License-Identifier: Apache-2.0
# labelpose: stereo label pose server for robotic bin picking.
cmake_minimum_required(VERSION 3.25)
project(labelpose VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# All executables land in build/bin so the README, tests and scripts find them in one place.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# Unity builds by default: CMake compiles each 16 files of a target as one, so OpenCV's, Catch2's
# and nlohmann-json's headers are parsed, and their templates instantiated, once per batch. The
# whole tree built in 212 s instead of 323 s here (docs/reliability.md, "CI time"). Each file still
# compiles alone with -DCMAKE_UNITY_BUILD=OFF, which CI's clang fuzz build uses to catch a file
# that leans on another's includes.
set(CMAKE_UNITY_BUILD ON CACHE BOOL "Compile the files of a target in batches (unity build)")
set(CMAKE_UNITY_BUILD_BATCH_SIZE 16 CACHE STRING "Files per unity batch")

option(LABELPOSE_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
set(LABELPOSE_SANITIZE "" CACHE STRING "Sanitizer build: '' | address | thread")
option(LABELPOSE_BUILD_TESTS "Build the test suite" ON)
option(LABELPOSE_BUILD_BENCH "Build the benchmark programs" ON)
option(LABELPOSE_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only; implies ASan+UBSan)" OFF)

include(GNUInstallDirs)
# The image codec module (drivers/CMakeLists.txt): where it is installed, and the way there from
# the programs' directories, relative so that `cmake --install --prefix` may move the whole tree.
set(LABELPOSE_MODULE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/labelpose)
file(RELATIVE_PATH LABELPOSE_MODULE_FROM_BINDIR ${CMAKE_INSTALL_FULL_BINDIR}
     ${CMAKE_INSTALL_FULL_LIBDIR}/labelpose)
file(RELATIVE_PATH LABELPOSE_MODULE_FROM_SBINDIR ${CMAKE_INSTALL_FULL_SBINDIR}
     ${CMAKE_INSTALL_FULL_LIBDIR}/labelpose)
include(cmake/LabelposeWarnings.cmake)

find_package(PkgConfig REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d video)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
find_package(PNG REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(JEMALLOC REQUIRED IMPORTED_TARGET jemalloc)
include(cmake/LabelposePch.cmake)

# Dependencies point one way: pipeline, drivers <- protocol (pipeline types only), config <- server, tools.
add_subdirectory(pipeline)
add_subdirectory(drivers)
add_subdirectory(protocol)
add_subdirectory(config)
add_subdirectory(server)
add_subdirectory(tools)

if(LABELPOSE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LABELPOSE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})

# The systemd unit names the installed paths; rewrite them for the chosen prefix.
file(READ ${PROJECT_SOURCE_DIR}/systemd/labelposed.service _labelposed_unit)
string(REPLACE "/usr/sbin/labelposed" "${CMAKE_INSTALL_FULL_SBINDIR}/labelposed" _labelposed_unit
       "${_labelposed_unit}")
string(REPLACE "/etc/labelpose/" "${CMAKE_INSTALL_FULL_SYSCONFDIR}/labelpose/" _labelposed_unit
       "${_labelposed_unit}")
file(WRITE ${PROJECT_BINARY_DIR}/systemd/labelposed.service "${_labelposed_unit}")
# Empty = <prefix>/lib/systemd/system, decided at install time so `cmake --install --prefix`
# moves it too (systemd reads /usr/lib/systemd/system and /usr/local/lib/systemd/system).
set(LABELPOSE_SYSTEMD_UNITDIR "" CACHE PATH
    "Where labelposed.service is installed (empty: <prefix>/lib/systemd/system)")
if(LABELPOSE_SYSTEMD_UNITDIR)
  install(FILES ${PROJECT_BINARY_DIR}/systemd/labelposed.service
          DESTINATION ${LABELPOSE_SYSTEMD_UNITDIR})
else()
  install(FILES ${PROJECT_BINARY_DIR}/systemd/labelposed.service DESTINATION lib/systemd/system)
endif()
# The demo, installed with its sample scenes and its paths made absolute, so
# `labelposed --config <datadir>/labelpose/demo.yaml` runs from any directory.
file(READ ${PROJECT_SOURCE_DIR}/config/demo.yaml _labelpose_demo)
string(REPLACE "data/sample/" "${CMAKE_INSTALL_FULL_DATADIR}/labelpose/sample/" _labelpose_demo
       "${_labelpose_demo}")
file(WRITE ${PROJECT_BINARY_DIR}/config/demo.yaml "${_labelpose_demo}")
install(FILES ${PROJECT_BINARY_DIR}/config/demo.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/labelpose)
install(DIRECTORY data/sample/ DESTINATION ${CMAKE_INSTALL_DATADIR}/labelpose/sample)
