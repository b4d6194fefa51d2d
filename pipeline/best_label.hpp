// SPDX-License-Identifier: Apache-2.0
// Stage 5: ranking the labels by the configured best-label strategy.
#pragma once

#include <vector>

#include "pipeline/label_pose.hpp"
#include "pipeline/pipeline_options.hpp"

namespace labelpose {

/// Score of one label under a strategy (higher is better): matches; minus the distance from the
/// camera (mm); the height along up_axis (mm); the cosine between z_axis and the direction to the
/// camera.
double best_label_score(const LabelPose& label, BestLabelStrategy strategy,
                        const cv::Vec3d& up_axis);

/// Sets each label's score and sorts best first (stable: ties keep their order).
void rank_labels(std::vector<LabelPose>& labels, BestLabelStrategy strategy,
                 const cv::Vec3d& up_axis);

}  // namespace labelpose
