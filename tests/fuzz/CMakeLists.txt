# SPDX-License-Identifier: Apache-2.0
# Fuzz targets for everything that parses outside input (issue 7). Each fuzz_<name>.cpp defines
# LLVMFuzzerTestOneInput. With LABELPOSE_FUZZ=ON (clang) it is a libFuzzer binary; in every other
# build it is linked with replay_main.cpp, which runs each file of corpus/<name>/ once, so the seed
# corpora and every input that once crashed stay in the normal test suite (label `fuzz`).
set(corpus_root ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
add_custom_target(labelpose_fuzz_targets)

# labelpose_fuzz_target(<name> LIBS ...)
function(labelpose_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  set(exe fuzz_${name})
  if(LABELPOSE_FUZZ)
    add_executable(${exe} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${exe} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp
                          ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
  endif()
  target_link_libraries(${exe} PRIVATE ${ARG_LIBS})
  labelpose_set_options(${exe})
  add_dependencies(labelpose_fuzz_targets ${exe})
  # libFuzzer runs the files given once with -runs=0; replay_main ignores the flag.
  add_test(NAME "fuzz: ${name} corpus replay" COMMAND ${exe} -runs=0 ${corpus_root}/${name})
  set_tests_properties("fuzz: ${name} corpus replay" PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()

labelpose_fuzz_target(modbus LIBS labelpose_protocol)
labelpose_fuzz_target(config LIBS labelpose_config)
labelpose_fuzz_target(calibration LIBS labelpose_pipeline)
labelpose_fuzz_target(image LIBS labelpose_drivers)
labelpose_fuzz_target(pixels LIBS labelpose_drivers)
labelpose_fuzz_target(robot_poses LIBS labelpose_config)
