// SPDX-License-Identifier: Apache-2.0
// A stereo pair made from the calibration alone, for running a pipeline once before it serves.
#pragma once

#include <opencv2/core.hpp>
#include <utility>

#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// One printed label on a box top, facing the left camera at the image centre, rendered into both
/// cameras through the calibration (lens distortion included), with blur and noise. Its size and
/// distance follow from the focal length and the baseline (about 48 px of disparity, a sixth of
/// the image wide), so the pipeline's every stage has work to do on it: the first run of a
/// pipeline pays for its allocations and lazily built tables, and a daemon does that run here
/// rather than on the PLC's first request. Empty images when the calibration gives no image
/// size.
std::pair<cv::Mat, cv::Mat> warm_up_pair(const StereoCalibration& calib);

}  // namespace labelpose
