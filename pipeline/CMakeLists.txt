# SPDX-License-Identifier: Apache-2.0
# The pose pipeline: calibration model, detection, matching, reconstruction, pose. Uses no other
# module of ours.
labelpose_module(pipeline PUBLIC_DEPS opencv_core opencv_imgproc opencv_features2d opencv_calib3d opencv_video
                 Eigen3::Eigen Threads::Threads
                 PRIVATE_DEPS yaml-cpp)
target_include_directories(labelpose_pipeline SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
