// SPDX-License-Identifier: Apache-2.0
// Line-fit refinement of a label quadrilateral (stub: returns the input unchanged).
#include "pipeline/edge_refiner.hpp"

#include <opencv2/calib3d.hpp>
#include <vector>

namespace labelpose {

Status EdgeRefinerOptions::validate() const {
  if (!(search_px > 0)) return Status::Fail("edge_refiner.search_px must be > 0");
  if (samples_per_px < 1) return Status::Fail("edge_refiner.samples_per_px must be >= 1");
  if (!(min_gradient >= 0)) return Status::Fail("edge_refiner.min_gradient must be >= 0");
  if (!(corner_margin_fraction >= 0 && corner_margin_fraction < 0.5))
    return Status::Fail("edge_refiner.corner_margin_fraction must be in [0, 0.5)");
  if (!(outlier_px > 0)) return Status::Fail("edge_refiner.outlier_px must be > 0");
  if (min_points_per_edge < 2) return Status::Fail("edge_refiner.min_points_per_edge must be >= 2");
  if (!(max_corner_shift_px > 0))
    return Status::Fail("edge_refiner.max_corner_shift_px must be > 0");
  return Status::Ok();
}

QuadRefinement refine_quad_edges(const cv::Mat& /*gray*/,
                                 const std::array<cv::Point2d, 4>& corners_px,
                                 const cv::Matx33d& camera_matrix, const cv::Mat& dist,
                                 const EdgeRefinerOptions& /*options*/) {
  QuadRefinement out;
  out.corners_px = corners_px;
  std::vector<cv::Point2d> in(corners_px.begin(), corners_px.end()), und;
  cv::undistortPoints(in, und, camera_matrix, dist);
  for (int i = 0; i < 4; ++i) out.corners_normalised[i] = und[i];
  out.ok = true;
  out.message = "stub: corners unchanged";
  return out;
}

}  // namespace labelpose
