# SPDX-License-Identifier: Apache-2.0
# The labelposed daemon: camera thread, pipeline worker, Modbus server, systemd integration.
labelpose_module(server PUBLIC_DEPS labelpose_config labelpose_pipeline labelpose_drivers
                 labelpose_protocol spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads)
add_executable(labelposed ${CMAKE_CURRENT_SOURCE_DIR}/labelposed_main.cpp)
target_link_libraries(labelposed PRIVATE labelpose_server)
labelpose_set_options(labelposed)
install(TARGETS labelposed RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
