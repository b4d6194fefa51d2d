# SPDX-License-Identifier: Apache-2.0
# The `labelpose` command line: one file per subcommand (<name>_command.cpp).
labelpose_module(tools PUBLIC_DEPS labelpose_pipeline labelpose_drivers labelpose_protocol
                 labelpose_config spdlog::spdlog PkgConfig::MODBUS)
add_executable(labelpose ${CMAKE_CURRENT_SOURCE_DIR}/labelpose_main.cpp)
# Memory in huge pages (see the file): large blocks by the program's operator new, the rest by
# jemalloc in its huge-page mode. Sanitizer runtimes (LABELPOSE_SANITIZE, and the fuzz build's
# ASan) bring their own operator new and malloc.
if(LABELPOSE_SANITIZE STREQUAL "" AND NOT LABELPOSE_FUZZ)
  target_sources(labelpose PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/huge_pages_main.cpp)
  target_link_libraries(labelpose PRIVATE PkgConfig::JEMALLOC)
  # `labelpose detect` ends without the libraries' teardown (tools/labelpose_main.cpp).
  target_compile_definitions(labelpose PRIVATE LABELPOSE_QUICK_EXIT)
endif()
target_link_libraries(labelpose PRIVATE labelpose_tools)
labelpose_set_options(labelpose)
install(TARGETS labelpose RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Each subcommand's file has its own usage text and error helper under the same names, so the
# commands are never compiled as one unity file (CI's sanitizer trees use unity builds).
set_target_properties(labelpose_tools PROPERTIES UNITY_BUILD OFF)
