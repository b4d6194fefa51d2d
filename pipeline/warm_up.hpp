// SPDX-License-Identifier: Apache-2.0
// A stereo pair made from the calibration alone, for running a pipeline once before it serves.
#pragma once

#include <opencv2/core.hpp>
#include <utility>

#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// The labels in warm_up_pair().
constexpr int kWarmUpLabels = 4;

/// Four printed labels on box tops, 2 x 2 around the image centre and facing the left camera,
/// rendered into both cameras through the calibration (lens distortion included, four samples
/// a pixel), with blur and noise. Their size and distance follow from the focal length and the
/// baseline (about 48 px of disparity, each label a tenth of the image wide), so the pipeline's
/// every stage, on both of its workers, has work to do on them: the first run of a pipeline
/// pays for its allocations and lazily built tables, and a daemon does that run here rather
/// than on the PLC's first request. Empty images when the calibration gives no image size.
std::pair<cv::Mat, cv::Mat> warm_up_pair(const StereoCalibration& calib);

}  // namespace labelpose
