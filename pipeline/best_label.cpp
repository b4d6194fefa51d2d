// SPDX-License-Identifier: Apache-2.0
// Best-label strategies.
#include "pipeline/best_label.hpp"

#include <algorithm>
#include <cmath>

namespace labelpose {

double best_label_score(const LabelPose& l, BestLabelStrategy strategy, const cv::Vec3d& up) {
  switch (strategy) {
    case BestLabelStrategy::most_matches:
      return l.matches;
    case BestLabelStrategy::nearest:
      return -cv::norm(l.centroid_mm);
    case BestLabelStrategy::highest:
      return l.centroid_mm.dot(up) / cv::norm(up);
    case BestLabelStrategy::least_tilt: {
      const double n = cv::norm(l.centroid_mm);
      return n > 0 ? -l.z_axis.dot(l.centroid_mm) / n : 0.0;
    }
  }
  return 0;
}

void rank_labels(std::vector<LabelPose>& labels, BestLabelStrategy strategy,
                 const cv::Vec3d& up_axis) {
  for (auto& l : labels) l.score = best_label_score(l, strategy, up_axis);
  std::stable_sort(labels.begin(), labels.end(),
                   [](const LabelPose& a, const LabelPose& b) { return a.score > b.score; });
}

}  // namespace labelpose
