// SPDX-License-Identifier: Apache-2.0
// Options of every pipeline stage. YAML key == field name, nested struct == YAML map under
// `pipeline:`.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "pipeline/result.hpp"

namespace labelpose {

/// "fast": reduced-resolution MSER, SIFT on label crops, corner + feature plane, refinements.
/// "paper": the published method as written (full-resolution MSER, whole-image SIFT, brute-force
/// matching, plane from triangulated feature matches only); the accuracy/speed reference.
enum class PipelineMethod { fast, paper };

/// How labels[0] (the best label) is chosen among the reported labels.
enum class BestLabelStrategy {
  most_matches,  ///< most feature correspondences (the best-supported label)
  nearest,       ///< smallest distance from the left camera centre
  highest,       ///< largest centroid coordinate along `up_axis`
  least_tilt,    ///< normal closest to the viewing direction (z axis toward the camera)
};

std::string_view to_string(PipelineMethod method);
std::string_view to_string(BestLabelStrategy strategy);
/// nullopt when `text` names no value; the caller builds the error message with the key.
std::optional<PipelineMethod> parse_pipeline_method(std::string_view text);
std::optional<BestLabelStrategy> parse_best_label_strategy(std::string_view text);

/// Stage 1, label detection per image (pipeline.detection.*).
struct DetectionOptions {
  int mser_delta = 5;             ///< MSER stability range Δ (grey levels)
  int mser_min_area = 400;        ///< smallest label region, full-resolution px²
  int mser_max_area = 250000;     ///< largest label region, full-resolution px²
  double detect_scale = 0.5;      ///< MSER runs on the image resized by this factor (0.1..1]
  double max_aspect_ratio = 4.0;  ///< long/short side in the image, perspective included
  double rdp_epsilon = 0.02;  ///< Ramer–Douglas–Peucker tolerance, fraction of the perimeter
  int border_margin_px = 4;   ///< quads closer than this to the image border are dropped
  double min_side_px = 12;    ///< shortest quad side accepted, full-resolution px
  double min_contrast = 25;   ///< label interior minus surrounding ring, grey levels
  double min_solidity = 0.8;  ///< region outline area / polygon area (occlusion notches)
  double cut_corner_max_fraction = 0.75;  ///< chamfer length / shorter adjacent side, at most
  double corner_window_px = 5;            ///< cornerSubPix half window when the edge refiner is off
  Status validate() const;
};

/// Stage 2, label matching (pipeline.matching.*).
struct MatchingOptions {
  int min_features_per_label = 40;     ///< SIFT contrast is lowered until this many are found
  int max_features_per_label = 100;    ///< strongest SIFT features kept per label
  double max_rotation_deg = 20;        ///< keypoint orientation difference, at most
  int max_octave_difference = 1;       ///< scale constraint: same or adjacent octave
  double ratio = 0.8;                  ///< Lowe ratio for uniqueness (best / second best)
  double epipolar_threshold_px = 1.5;  ///< sqrt(d(x',Fx)² + d(x,Fᵀx')²) at most, undistorted px
  int min_label_matches = 6;           ///< fewer votes: the left/right pair is not accepted
  int roi_margin_px = 6;               ///< crop margin around each label for SIFT
  double feature_scale = 1.0;    ///< label crops are resized by at most this before SIFT (0.25..1];
                                 ///< larger labels are reduced to a 48 px shorter side
  double centroid_band_px = 40;  ///< right label candidates: left centroid's epipolar band
  /// Fast method: outlines of four whole sides and no cut corner are paired by tracking corners
  /// of their print (track_labels); the others, and what that leaves unpaired, by SIFT. False:
  /// SIFT for every label.
  bool track_corners = true;
  Status validate() const;
};

/// Stage 3, reconstruction (pipeline.reconstruction.*).
struct ReconstructionOptions {
  double plane_inlier_sigma = 3.0;      ///< robust plane: inliers within this many residual sigmas
  int ransac_iterations = 100;          ///< hypotheses of the robust plane fit
  int min_plane_points = 6;             ///< fewer triangulated inliers: the label is dropped
  double corner_weight = 20;            ///< weight of each triangulated corner vs one feature point
  double max_corner_transfer_px = 1.0;  ///< left/right corner pair: epipolar distance at most (px)
  /// A label carries print: print_spread() of its left outline at least this (0 turns it off).
  /// Cardboard (a box whose label is hidden, taken for a label) measures 0.1-0.2, printed labels
  /// 0.35 and more.
  double min_print_spread = 0.25;
  Status validate() const;
};

/// Optional refinements (pipeline.refine.*).
struct RefineOptions {
  bool edges = true;        ///< line fits along the label edges (pipeline/edge_refiner.hpp)
  bool photometric = true;  ///< direct plane refinement (pipeline/photometric_refiner.hpp)
  Status validate() const;
};

/// All options of one Pipeline (YAML section `pipeline:`).
struct PipelineOptions {
  PipelineMethod method = PipelineMethod::fast;
  DetectionOptions detection;
  MatchingOptions matching;
  ReconstructionOptions reconstruction;
  RefineOptions refine;
  BestLabelStrategy best_label = BestLabelStrategy::most_matches;
  cv::Vec3d up_axis{0, -1, 0};  ///< "up" in the left camera frame, for best_label: highest
  int threads = 2;              ///< worker threads for per-image / per-label work (1..64)
  Status validate() const;

  /// The published method's settings: method paper, full-resolution detection, no refinement.
  static PipelineOptions paper();
};

}  // namespace labelpose
