# SPDX-License-Identifier: Apache-2.0
# Test support shared by tests/ and bench/: the synthetic stereo scene renderer with ground truth.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(sources)
  add_library(labelpose_test_support STATIC ${sources})
else()
  add_library(labelpose_test_support INTERFACE)
endif()
if(sources)
  target_include_directories(labelpose_test_support PUBLIC ${PROJECT_SOURCE_DIR})
  # Tests and benchmarks write and read their images with OpenCV directly; the programs of ours
  # load imgcodecs only on first use (drivers/codec_module.hpp).
  target_link_libraries(labelpose_test_support PUBLIC labelpose_pipeline opencv_imgcodecs)
  labelpose_set_options(labelpose_test_support)
else()
  target_include_directories(labelpose_test_support INTERFACE ${PROJECT_SOURCE_DIR})
  target_link_libraries(labelpose_test_support INTERFACE labelpose_pipeline opencv_imgcodecs)
endif()
