# SPDX-License-Identifier: Apache-2.0
# Modbus TCP register map and server for the robot PLC. Uses only the pipeline's result types.
labelpose_module(protocol PUBLIC_DEPS labelpose_pipeline PkgConfig::MODBUS Threads::Threads)
