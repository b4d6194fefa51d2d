// SPDX-License-Identifier: Apache-2.0
// The pose of one label and the result of one pipeline run: what every consumer (JSON, Modbus,
// daemon, status page) reads.
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace labelpose {

/// Pose of one label, everything in the left camera frame (x right, y down, z forward), mm.
/// The axes form a right-handed orthonormal frame: x_axis along the long side, y_axis along the
/// short side, z_axis the plane normal pointing toward the camera (z_axis . centroid < 0).
struct LabelPose {
  cv::Vec3d centroid_mm{0, 0, 0};
  cv::Vec3d x_axis{1, 0, 0};
  cv::Vec3d y_axis{0, 1, 0};
  cv::Vec3d z_axis{0, 0, -1};
  std::array<cv::Vec3d, 4> corners_mm{};         ///< the full rectangle, same order as the pixels
  std::array<cv::Point2d, 4> corners_left_px{};  ///< distorted (raw image) pixel coordinates
  std::array<cv::Point2d, 4> corners_right_px{};
  double long_side_mm = 0;
  double short_side_mm = 0;
  int matches = 0;          ///< feature correspondences that support this label
  double plane_rms_mm = 0;  ///< residual of the plane fit
  double score = 0;         ///< ranking score of the best-label strategy (higher is better)
  bool cut_corner = false;  ///< one corner was cut off; the reported corners are the full rectangle
};

/// Per-stage wall time of one run in milliseconds.
struct StageTimings {
  double detect_ms = 0;
  double match_ms = 0;
  double reconstruct_ms = 0;
  double refine_ms = 0;
  double total_ms = 0;
};

/// An outline the left image's detector found (or one recovered there) that is not among the
/// labels reported, with the check that dropped it: what a technician asks "why not this one?"
/// with, and what the benchmark explains its misses by.
struct DroppedCandidate {
  cv::Point2d centroid_left_px;  ///< distorted (raw image) pixels
  std::string reason;
};

/// The result of running the pipeline on one stereo pair. `labels` are ordered by the best-label
/// strategy: labels[0] is the best one. Zero labels is a normal outcome.
struct PipelineResult {
  bool ok = false;  ///< false: the pipeline could not run (message says why)
  std::string message = "failure: not run";
  std::vector<LabelPose> labels;
  int best = -1;  ///< index into labels, -1 when there is none (0 otherwise)
  StageTimings timing;
  int left_candidates = 0;  ///< labels detected in the left image before pairing
  int right_candidates = 0;
  /// Labels whose outline the detector found in one image only: found in the other along the
  /// epipolar line and reconstructed (included in `labels`).
  int recovered_labels = 0;
  /// The median edge blur of each image's label outlines (px, Gaussian sigma; 0: none fitted).
  /// Two cameras focused alike show about the same.
  double left_blur_px = 0, right_blur_px = 0;
  /// The two differed enough that the sharper image was smoothed to the other's blur before its
  /// outlines were refined, and for everything after (the fast method; docs/pipeline.md).
  bool blur_matched = false;
  /// Left outlines dropped on the way, each with its reason (diagnostics; not in the JSON).
  std::vector<DroppedCandidate> dropped;
};

}  // namespace labelpose
