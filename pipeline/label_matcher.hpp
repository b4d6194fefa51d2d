// SPDX-License-Identifier: Apache-2.0
// Stage 2: SIFT features on the label areas, constrained matching, left/right label pairing.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/label_detector.hpp"
#include "pipeline/pipeline_options.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// SIFT features of one label in one image. Keypoints in raw full-resolution pixels; `undistorted`
/// holds the same points in undistorted normalised coordinates (x/z, y/z).
struct LabelFeatures {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;  ///< CV_32F, one row per keypoint
  std::vector<cv::Point2d> undistorted;
};

/// Features of one label crop: SIFT on the label's bounding box (+ margin) with the label mask,
/// never a full-image pyramid. Lowers the contrast threshold once when fewer than
/// options.min_features_per_label are found.
LabelFeatures extract_label_features(const cv::Mat& gray, const LabelQuad& quad,
                                     const MatchingOptions& options);

/// The paper's variant: one SIFT pass over the whole image masked by all labels, keypoints then
/// grouped into their labels.
std::vector<LabelFeatures> extract_features_whole_image(const cv::Mat& gray,
                                                        const std::vector<LabelQuad>& quads,
                                                        const MatchingOptions& options);

/// Fills LabelFeatures::undistorted for one camera.
void undistort_features(LabelFeatures& features, const cv::Matx33d& camera_matrix,
                        const cv::Mat& dist);

/// One feature correspondence between a left and a right label (undistorted normalised coords).
struct FeatureMatch {
  cv::Point2d left;
  cv::Point2d right;
  cv::Point2d left_px;  ///< raw pixels, for drawing
  cv::Point2d right_px;
  double epipolar_px = 0;  ///< sqrt(d(x',Fx)² + d(x,Fᵀx')²), undistorted pixels
};

/// A left label paired with a right label and the matches that voted for it.
struct LabelPair {
  int left = -1;
  int right = -1;
  std::vector<FeatureMatch> matches;
};

struct StereoMatches {
  std::vector<LabelPair> pairs;
  int candidate_matches = 0;  ///< after ratio/rotation/scale/uniqueness
  int epipolar_rejected = 0;
  double time_ms = 0;
};

/// Matches every left label against the right labels whose centroids lie in the epipolar band of
/// its centroid (all right labels when `all_candidates`), then pairs labels one-to-one by votes.
/// F: the calibration's fundamental matrix (undistorted pixels).
StereoMatches match_labels(const std::vector<LabelQuad>& left_quads,
                           const std::vector<LabelFeatures>& left_features,
                           const std::vector<LabelQuad>& right_quads,
                           const std::vector<LabelFeatures>& right_features,
                           const StereoCalibration& calib, const MatchingOptions& options,
                           bool all_candidates, int threads);

/// The fast method's matcher: corners (Shi-Tomasi) inside each left label, tracked into every
/// right label of its epipolar band by pyramidal Lucas-Kanade from the centroids' offset, kept
/// when the track comes back to within 0.5 px, lands inside the right label and keeps the
/// epipolar constraint; then the same one-to-one pairing by votes as match_labels.
StereoMatches track_labels(const cv::Mat& left_gray, const cv::Mat& right_gray,
                           const std::vector<LabelQuad>& left_quads,
                           const std::vector<LabelQuad>& right_quads,
                           const StereoCalibration& calib, const MatchingOptions& options,
                           int threads);

/// The right labels whose centroid lies in the epipolar band of any of `left_quads`' centroids
/// (the candidates match_labels would consider), in increasing order.
std::vector<int> band_candidates(const std::vector<LabelQuad>& left_quads,
                                 const std::vector<LabelQuad>& right_quads,
                                 const StereoCalibration& calib, const MatchingOptions& options);

/// Symmetric epipolar distance sqrt(d(x',Fx)² + d(x,Fᵀx')²) for undistorted pixel points.
double epipolar_error_px(const cv::Matx33d& F, const cv::Point2d& left_px,
                         const cv::Point2d& right_px);

/// Normalised coordinates to undistorted pixels (the camera matrix M alone, no distortion), the
/// points epipolar_error_px takes.
inline cv::Point2d normalised_to_px(const cv::Matx33d& M, const cv::Point2d& n) {
  return {M(0, 0) * n.x + M(0, 1) * n.y + M(0, 2), M(1, 1) * n.y + M(1, 2)};
}

}  // namespace labelpose
