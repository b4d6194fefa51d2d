# SPDX-License-Identifier: Apache-2.0
# YAML configuration mapped onto the other modules' option structs.
labelpose_module(config PUBLIC_DEPS labelpose_pipeline labelpose_drivers labelpose_protocol yaml-cpp)
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/labelposed.example.yaml
        DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/labelpose OPTIONAL)
