// SPDX-License-Identifier: Apache-2.0
// The picture a technician looks at first: both images side by side with what the pipeline found.
#pragma once

#include <opencv2/core.hpp>

#include "pipeline/label_pose.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// Left and right image side by side (CV_8UC3, width 2w), each label's outline in both images, its
/// index (labels[i] → "i", the best one highlighted), its x/y/z axes projected into both images,
/// and a line joining the left and right centroid of each pair. Gray or BGR inputs.
cv::Mat annotate(const cv::Mat& left, const cv::Mat& right, const PipelineResult& result,
                 const StereoCalibration& calib);

}  // namespace labelpose
