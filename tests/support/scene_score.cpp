// SPDX-License-Identifier: Apache-2.0
// Matching of detections to truth labels and the error measures the benchmark reports.
#include "tests/support/scene_score.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace labelpose::testing {
namespace {

// Hidden by a few pixels only, and inside both images: what a fully visible label looks like.
bool nearly_visible(const TruthLabel& t) {
  return t.occluded_px_left + t.occluded_px_right > 0 && t.inside_images &&
         t.occluded_px_left <= kNearlyVisibleHidden * quad_area(t.pose.corners_left_px) &&
         t.occluded_px_right <= kNearlyVisibleHidden * quad_area(t.pose.corners_right_px);
}

double angle_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  const double c = a.dot(b) / (cv::norm(a) * cv::norm(b));
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

}  // namespace

double quad_area(const std::array<cv::Point2d, 4>& q) {
  double a = 0;
  for (int k = 0; k < 4; ++k) a += q[k].x * q[(k + 1) % 4].y - q[(k + 1) % 4].x * q[k].y;
  return std::abs(a) / 2;
}

SceneScore score_scene(const Scene& scene, const PipelineResult& result) {
  SceneScore score;
  for (const auto& t : scene.labels) score.truth_visible += t.fully_visible ? 1 : 0;
  score.detected = static_cast<int>(result.labels.size());
  std::vector<char> used(scene.labels.size(), 0);
  std::vector<int> match_of(result.labels.size(), -1);
  for (size_t d = 0; d < result.labels.size(); ++d) {
    const LabelPose& est = result.labels[d];
    int best = -1;
    double best_dist = 1e18;
    for (size_t t = 0; t < scene.labels.size(); ++t) {
      const LabelPose& truth = scene.labels[t].pose;
      const double dist = cv::norm(est.centroid_mm - truth.centroid_mm);
      if (dist <= 0.3 * truth.short_side_mm && dist < best_dist)
        best = static_cast<int>(t), best_dist = dist;
    }
    if (best < 0 || used[best] || !scene.labels[best].fully_visible) {
      ++score.false_positives;
      if (best >= 0 && !used[best] && nearly_visible(scene.labels[best]))
        ++score.false_positives_nearly_visible;
      if (best >= 0) used[best] = 1;
      continue;
    }
    used[best] = 1;
    match_of[d] = best;
    ++score.true_positives;
    const LabelPose& truth = scene.labels[best].pose;
    LabelError e{};
    e.truth_index = best;
    e.centroid_mm = cv::norm(est.centroid_mm - truth.centroid_mm);
    e.distance_mm = std::abs(cv::norm(est.centroid_mm) - cv::norm(truth.centroid_mm));
    e.normal_deg = angle_deg(est.z_axis, truth.z_axis);
    // The long axis has no preferred sign: compare its projection into the true plane mod 180.
    const cv::Vec3d x_in_plane = est.x_axis - est.x_axis.dot(truth.z_axis) * truth.z_axis;
    const double a = cv::norm(x_in_plane) > 1e-12 ? angle_deg(x_in_plane, truth.x_axis) : 90.0;
    e.in_plane_deg = std::min(a, 180.0 - a);
    e.size_error = std::max(std::abs(est.long_side_mm / truth.long_side_mm - 1.0),
                            std::abs(est.short_side_mm / truth.short_side_mm - 1.0));
    score.errors.push_back(e);
  }
  if (result.best >= 0 && result.best < static_cast<int>(result.labels.size()))
    score.best_valid = match_of[result.best] >= 0;
  return score;
}

}  // namespace labelpose::testing
