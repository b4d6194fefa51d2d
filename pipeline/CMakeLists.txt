# SPDX-License-Identifier: Apache-2.0
# The pose pipeline: calibration model, detection, matching, reconstruction, pose. Uses no other
# module of ours.
labelpose_module(pipeline PUBLIC_DEPS ${OpenCV_LIBS} Eigen3::Eigen Threads::Threads
                 PRIVATE_DEPS yaml-cpp)
target_include_directories(labelpose_pipeline SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
