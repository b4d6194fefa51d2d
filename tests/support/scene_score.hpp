// SPDX-License-Identifier: Apache-2.0
// Scores a pipeline result against the ground truth of a rendered scene.
#pragma once

#include <vector>

#include "pipeline/label_pose.hpp"
#include "tests/support/scene_renderer.hpp"

namespace labelpose::testing {

/// Error of one detection against the truth label it matched.
struct LabelError {
  int truth_index;      ///< index into Scene::labels
  double centroid_mm;   ///< |c_est - c_true|
  double distance_mm;   ///< the paper's measure: | |c_est| - |c_true| |
  double normal_deg;    ///< angle between estimated and true z axes
  double in_plane_deg;  ///< angle of the estimated x axis in the true plane, modulo 180 deg
  /// The larger of |long_est / long_true - 1| and |short_est / short_true - 1|. Over
  /// kOtherOutlineSizeError, see other_outline().
  double size_error;
};

/// A true positive whose size is off by more than this is the outline of something else around
/// the label (its box top, mostly, which shares its centroid): the scorer matches by centroid only.
constexpr double kOtherOutlineSizeError = 0.25;
inline bool other_outline(const LabelError& e) { return e.size_error > kOtherOutlineSizeError; }

/// A label's share of hidden pixels (per image) up to which SceneScore counts it as nearly visible.
constexpr double kNearlyVisibleHidden = 0.01;

/// Counts and errors of one pipeline run on one scene.
struct SceneScore {
  int truth_visible = 0;  ///< fully visible truth labels (the ones a detector should report)
  int detected = 0;       ///< result.labels.size()
  int true_positives = 0, false_positives = 0;
  /// Of the false positives: a label inside both images of which a few pixels are hidden (at
  /// most kNearlyVisibleHidden of them in each image), found there. Still false positives; this
  /// says how many of them no image can tell from a fully visible label.
  int false_positives_nearly_visible = 0;
  bool best_valid = false;         ///< labels[best] matches a fully visible truth label
  std::vector<LabelError> errors;  ///< one per true positive
};

/// Area of a quad (px², either orientation).
double quad_area(const std::array<cv::Point2d, 4>& q);

/// A detection matches a truth label when its centroid is within 0.3 * short side of the truth
/// centroid (closest truth first, each truth matched once). A detection of a label that is not
/// fully visible, a second detection of the same label, or one matching nothing is a false
/// positive.
SceneScore score_scene(const Scene& scene, const PipelineResult& result);

}  // namespace labelpose::testing
