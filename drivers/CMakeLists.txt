# SPDX-License-Identifier: Apache-2.0
# Camera drivers behind StereoSource: Aravis (GenICam) and file-backed. Uses no other module of ours.
# Aravis is public so tests/drivers can serve fake GigE cameras from the test process; the public
# headers of this module do not include it.
labelpose_module(drivers PUBLIC_DEPS opencv_core opencv_imgproc Threads::Threads PkgConfig::ARAVIS
                 PRIVATE_DEPS PNG::PNG ${CMAKE_DL_LIBS})
target_include_directories(labelpose_drivers SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# OpenCV's imgcodecs, loaded by drivers/image_codecs.cpp on first use, not linked: linking it
# costs every program ~100 ms at start (drivers/codec_module.hpp). It lands in <libdir>/labelpose
# beside bin/ and sbin/, in the build tree (where every program is in bin/) as installed; the
# programs look for it there, from their own path. Not a library our code links: a plugin of
# this module.
add_library(labelpose_opencv_codecs MODULE ${CMAKE_CURRENT_SOURCE_DIR}/opencv_codecs/module.cpp)
target_include_directories(labelpose_opencv_codecs PRIVATE ${PROJECT_SOURCE_DIR})
target_include_directories(labelpose_opencv_codecs SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(labelpose_opencv_codecs PRIVATE opencv_imgcodecs opencv_core
                      labelpose_build_options)
set_target_properties(labelpose_opencv_codecs PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin/${LABELPOSE_MODULE_FROM_BINDIR}
  CXX_VISIBILITY_PRESET hidden)
# Every program that reads or writes images through labelpose_drivers needs the module built.
add_dependencies(labelpose_drivers labelpose_opencv_codecs)
target_compile_definitions(labelpose_drivers PRIVATE
  LABELPOSE_CODEC_MODULE_FROM_BINDIR="${LABELPOSE_MODULE_FROM_BINDIR}"
  LABELPOSE_CODEC_MODULE_FROM_SBINDIR="${LABELPOSE_MODULE_FROM_SBINDIR}")
install(TARGETS labelpose_opencv_codecs LIBRARY DESTINATION ${LABELPOSE_MODULE_INSTALL_DIR})
