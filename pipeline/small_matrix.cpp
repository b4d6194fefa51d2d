// SPDX-License-Identifier: Apache-2.0
// read_small_matrix: size checks before OpenCV's FileStorage allocates a matrix.
#include "pipeline/small_matrix.hpp"

#include <new>

namespace labelpose {

Status read_small_matrix(const cv::FileNode& node, const std::string& key, int max_side,
                         cv::Mat& out) {
  out.release();
  if (!node.isMap()) return Status::Fail(key + ": not an opencv-matrix");
  for (const char* dim : {"rows", "cols"}) {
    const cv::FileNode n = node[dim];
    if (!n.isInt() || static_cast<int>(n) < 1 || static_cast<int>(n) > max_side) {
      return Status::Fail(key + ": " + dim + " must be an integer 1.." + std::to_string(max_side));
    }
  }
  if (!node["dt"].isString()) return Status::Fail(key + ": dt must name the element type");
  try {
    node >> out;
  } catch (const cv::Exception& e) {
    return Status::Fail(key + ": " + e.err);
  } catch (const std::bad_alloc&) {
    return Status::Fail(key + ": out of memory");
  }
  if (out.empty()) return Status::Fail(key + ": not an opencv-matrix");
  return Status::Ok();
}

}  // namespace labelpose
