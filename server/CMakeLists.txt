# SPDX-License-Identifier: Apache-2.0
# The labelposed daemon: camera thread, pipeline worker, Modbus server, systemd integration,
# status page and metrics (cpp-httplib and prometheus-cpp's core, both from Debian).
# GLOBAL: the integration tests use the same HTTP client library.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(prometheus-cpp CONFIG REQUIRED)
labelpose_module(server PUBLIC_DEPS labelpose_config labelpose_pipeline labelpose_drivers
                 labelpose_protocol spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads
                 PRIVATE_DEPS PkgConfig::HTTPLIB prometheus-cpp::core)

# The status page is one self-contained HTML file, compiled in as a string: edit
# status_page.html, and CMake (re-run by the build when the file changes) regenerates the source.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/status_page.html LABELPOSE_STATUS_PAGE)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/status_page_html.cpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/status_page_html.cpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${CMAKE_CURRENT_SOURCE_DIR}/status_page.html)
target_sources(labelpose_server PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/status_page_html.cpp)
target_compile_definitions(labelpose_server PRIVATE LABELPOSE_VERSION="${PROJECT_VERSION}")

add_executable(labelposed ${CMAKE_CURRENT_SOURCE_DIR}/labelposed_main.cpp)
target_link_libraries(labelposed PRIVATE labelpose_server)
labelpose_set_options(labelposed)
install(TARGETS labelposed RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
