# SPDX-License-Identifier: Apache-2.0
# Camera drivers behind StereoSource: Aravis (GenICam) and file-backed. Uses no other module of ours.
# Aravis is public so tests/drivers can serve fake GigE cameras from the test process; the public
# headers of this module do not include it.
labelpose_module(drivers PUBLIC_DEPS opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads
                 PkgConfig::ARAVIS)
target_include_directories(labelpose_drivers SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
