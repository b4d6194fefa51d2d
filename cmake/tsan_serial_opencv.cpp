// SPDX-License-Identifier: Apache-2.0
// Linked into every executable of a TSan build (LABELPOSE_SANITIZE=thread): OpenCV runs serially.
// Debian's OpenCV runs cv::parallel_for_ (inside cvtColor, GaussianBlur, our own loops, ...) on
// TBB, which is not built with TSan: TSan cannot see TBB's hand-overs and reports every parallel
// loop as a race. With OpenCV serial, each thread of ours is still checked against the others.
#include <opencv2/core/utility.hpp>

namespace {
const bool kOpenCvSerial = [] {
  cv::setNumThreads(0);  // 0: parallel_for_ runs the whole range on the calling thread
  return true;
}();
}  // namespace
