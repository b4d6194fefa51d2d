# SPDX-License-Identifier: Apache-2.0
# Warning and sanitizer flags applied to every target of ours through labelpose_set_options().
add_library(labelpose_build_options INTERFACE)
target_compile_options(labelpose_build_options INTERFACE -Wall -Wextra -Wshadow)
if(LABELPOSE_WERROR)
  # GCC 12's middle-end warnings below fire falsely inside libstdc++'s std::string (GCC bugs
  # 105651, 107138) depending on string lengths, even on the length of the build path: a clean
  # clone elsewhere failed where the developer's tree passed. They stay warnings, not errors.
  target_compile_options(labelpose_build_options INTERFACE -Werror
    $<$<CXX_COMPILER_ID:GNU>:-Wno-error=array-bounds -Wno-error=stringop-overflow
    -Wno-error=dangling-pointer -Wno-error=restrict>)
endif()
# Sanitizer instrumentation changes GCC's inlining so that -Wmaybe-uninitialized fires falsely
# inside yaml-cpp's headers (GCC's manual warns of this); it stays a warning in those builds.
if(NOT LABELPOSE_SANITIZE STREQUAL "" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(labelpose_build_options INTERFACE -Wno-error=maybe-uninitialized)
endif()
# Unity builds (the default, CMakeLists.txt) compile several of a target's files as one: GCC then
# sees each file as an included header and warns that a class holding a member of an
# anonymous-namespace type has internal linkage, which is only true of headers. The warning is off
# in those builds; -DCMAKE_UNITY_BUILD=OFF compiles every file alone, with it.
if(CMAKE_UNITY_BUILD AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(labelpose_build_options INTERFACE -Wno-subobject-linkage)
endif()
# Sanitizer builds compile with -O1 -g1 (after the build type's -O2 -g, so these win) unless the
# build type is Debug: -g1 keeps the line tables the sanitizers' stack traces need (file:line of
# every frame) and drops the variable and type info only a debugger uses. Measured on five of our
# heaviest files under TSan, -O1 -g1 took 0.6x the compile CPU of -O2 -g and made objects 3-8x
# smaller (faster links); CI builds both sanitizer trees, so this is most of its build time.
# -O1 is the level the ASan and TSan manuals suggest; it costs some run time in our own code
# (`labelpose detect` on the sample pair under TSan: 2.6-3.4 s user CPU against 2.0-2.7 s at -O2 -g,
# on a loaded machine), less than the build time it saves (docs/reliability.md, "CI").
if(NOT LABELPOSE_SANITIZE STREQUAL "")
  target_compile_options(labelpose_build_options INTERFACE $<$<NOT:$<CONFIG:Debug>>:-O1 -g1>)
endif()
if(LABELPOSE_SANITIZE STREQUAL "address")
  # Targets named in LABELPOSE_ASAN_UNINSTRUMENTED compile without ASan and UBSan; see there.
  target_compile_options(labelpose_build_options INTERFACE
    "$<$<NOT:$<BOOL:$<TARGET_PROPERTY:LABELPOSE_NO_ASAN>>>:-fsanitize=address,undefined;-fno-sanitize-recover=undefined>"
    -fno-omit-frame-pointer)
  target_link_options(labelpose_build_options INTERFACE -fsanitize=address,undefined)
elseif(LABELPOSE_SANITIZE STREQUAL "thread")
  # Targets named in LABELPOSE_TSAN_UNINSTRUMENTED compile without TSan, as OpenCV does; see there.
  target_compile_options(labelpose_build_options INTERFACE
    $<$<NOT:$<BOOL:$<TARGET_PROPERTY:LABELPOSE_NO_TSAN>>>:-fsanitize=thread> -fno-omit-frame-pointer)
  target_link_options(labelpose_build_options INTERFACE -fsanitize=thread)
elseif(NOT LABELPOSE_SANITIZE STREQUAL "")
  message(FATAL_ERROR "LABELPOSE_SANITIZE must be '', 'address' or 'thread', not '${LABELPOSE_SANITIZE}'")
endif()
# libFuzzer builds (tests/fuzz): every library of ours gets coverage instrumentation, and ASan +
# UBSan so a fuzzer stops at the first bad access, not only at a crash. libFuzzer ships with clang.
if(LABELPOSE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "LABELPOSE_FUZZ=ON needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  if(LABELPOSE_SANITIZE STREQUAL "thread")
    message(FATAL_ERROR "LABELPOSE_FUZZ=ON brings ASan+UBSan; it cannot be combined with LABELPOSE_SANITIZE=thread")
  endif()
  # GCC-only warning names in our `#pragma GCC diagnostic` lines are not errors for clang.
  target_compile_options(labelpose_build_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
    -fno-omit-frame-pointer -fno-sanitize-recover=undefined -Wno-unknown-warning-option)
  target_link_options(labelpose_build_options INTERFACE -fsanitize=address,undefined)
endif()

# TSan builds: the libraries named here compile without TSan instrumentation, like OpenCV. Under
# TSan the pipeline has no threads of its own (OpenCV runs serially, cmake/tsan_serial_opencv.cpp),
# so TSan has nothing to find inside it, but instrumenting its pixel loops made a LOCATE 6-7x
# slower and the integration tests too slow for CI. The daemon's threads (server, drivers,
# protocol, config, tools and the tests) stay instrumented, and so does every hand-over of a frame
# or a result between them; what TSan cannot see is a race whose both sides are inside these
# libraries, and they run on one thread. The scene renderer of the tests is the other pixel loop.
set(LABELPOSE_TSAN_UNINSTRUMENTED "labelpose_pipeline;labelpose_test_support" CACHE STRING
    "TSan builds: targets compiled without TSan instrumentation (one thread each under TSan)")

# ASan builds: the libraries named here compile without ASan and UBSan instrumentation. The scene
# renderer of the tests draws every test scene pixel by pixel; it is test code, checked in the
# plain suite and by the pipeline's tests of what it renders, and instrumenting it only slowed the
# pipeline's tests under ASan. Its allocations still go through ASan's allocator, so the pipeline
# reading past an image the renderer made is still caught.
set(LABELPOSE_ASAN_UNINSTRUMENTED "labelpose_test_support" CACHE STRING
    "ASan builds: targets compiled without ASan and UBSan instrumentation")

# Third-party headers are included as SYSTEM so their warnings never fail our -Werror build.
function(labelpose_set_options target)
  target_link_libraries(${target} PRIVATE labelpose_build_options)
  set(uninstrumented FALSE)
  if(LABELPOSE_SANITIZE STREQUAL "thread" AND target IN_LIST LABELPOSE_TSAN_UNINSTRUMENTED)
    set_target_properties(${target} PROPERTIES LABELPOSE_NO_TSAN ON)
    set(uninstrumented TRUE)
  endif()
  if(LABELPOSE_SANITIZE STREQUAL "address" AND target IN_LIST LABELPOSE_ASAN_UNINSTRUMENTED)
    set_target_properties(${target} PROPERTIES LABELPOSE_NO_ASAN ON)
    set(uninstrumented TRUE)
  endif()
  get_target_property(type ${target} TYPE)
  # TSan builds: every program runs OpenCV serially (cmake/tsan_serial_opencv.cpp says why).
  if(LABELPOSE_SANITIZE STREQUAL "thread" AND type STREQUAL "EXECUTABLE")
    target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/cmake/tsan_serial_opencv.cpp)
    target_include_directories(${target} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
    target_link_libraries(${target} PRIVATE opencv_core)
  endif()
  # The shared precompiled headers (cmake/LabelposePch.cmake), unless the target has its own.
  # (Not for uninstrumented targets: GCC refuses a PCH built with other sanitizer flags.)
  if(TARGET labelpose_pch AND NOT uninstrumented)
    get_target_property(reuse ${target} PRECOMPILE_HEADERS_REUSE_FROM)
    if(NOT reuse)
      target_precompile_headers(${target} REUSE_FROM labelpose_pch)
    endif()
  endif()
endfunction()

# labelpose_module(<folder> [PUBLIC_DEPS deps...] [PRIVATE_DEPS deps...])
# One static library per top-level folder, named labelpose_<folder>, built from every .cpp in
# it (not in subfolders). Includes are spelled from the repository root: "pipeline/x.hpp".
function(labelpose_module folder)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${folder}/*.cpp)
  list(FILTER sources EXCLUDE REGEX ".*_main\\.cpp$")
  add_library(labelpose_${folder} STATIC ${sources})
  target_include_directories(labelpose_${folder} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(labelpose_${folder} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  labelpose_set_options(labelpose_${folder})
endfunction()
