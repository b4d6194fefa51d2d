// SPDX-License-Identifier: Apache-2.0
// Stage 1: label quadrilaterals in one image (MSER → outer contours → convex 4-gons, cut corners).
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "pipeline/pipeline_options.hpp"

namespace labelpose {

/// One label outline in one image. Corners are raw (distorted) full-resolution pixels, ordered
/// clockwise as seen on screen (y down). A cut-corner label reports the full rectangle: the
/// missing corner is where its two neighbouring sides meet.
struct LabelQuad {
  std::array<cv::Point2d, 4> corners_px{};
  bool cut_corner = false;
  int cut_index = -1;  ///< which corner is the reconstructed one, -1 none
  /// When cut_corner: the chamfer's two ends as the detector found them (raw full-resolution px),
  /// the cut polygon's corners on either side of the missing one.
  std::array<cv::Point2d, 2> chamfer_px{};
  /// A cut corner found by the search inside a region that gave no quad. There a box over the
  /// label's corner, the two boxes' tops one region, looks the same as a chamfer in one image;
  /// the pipeline reports such a label only where the rig can tell the two apart and the edges at
  /// the cut corner lie on the label's plane (pipeline/edge_on_plane.hpp).
  bool cut_unconfirmed = false;
  cv::Point2d centroid_px{0, 0};
  double area_px = 0;    ///< polygon area, full-resolution px²
  double mean_grey = 0;  ///< interior mean (detection resolution)
  double contrast = 0;   ///< interior mean minus the surrounding ring's mean
};

/// What detect() found, with counts for diagnostics.
struct LabelDetections {
  std::vector<LabelQuad> quads;
  int regions = 0;            ///< MSER regions within the area limits
  int polygons = 0;           ///< convex 4- or 5-gons before the contrast/nesting filters
  int rejected_border = 0;    ///< touching the border margin
  int rejected_shape = 0;     ///< not a clean convex quad (occlusion notch, wrong shape)
  int rejected_contrast = 0;  ///< not brighter than their surroundings
  int merged = 0;             ///< duplicates (nested MSER levels) and boxes around labels dropped
  int found_in_regions = 0;   ///< labels found inside a region that gave no quad (a box)
  double time_ms = 0;
};

/// Which of MSER's two passes run. A label is bright paper on darker cardboard: a quad must be
/// brighter than its ring (min_contrast), so regions darker than their surroundings (MSER's first
/// pass, regions of dark pixels growing as the threshold rises) only cost time: 40 % of the
/// detector's. `both` is OpenCV's default, kept for the paper-faithful method.
enum class MserRegions { bright, both };

/// What the search inside a region that gives no quad does with a label it finds with a cut
/// corner: `mark` it (LabelQuad::cut_unconfirmed) for the fast pipeline's stereo tests, or `drop`
/// it, as the detector did until 24 Dec 2026 and the paper-faithful method, which has no such
/// tests, still does.
enum class RegionCutCorners { mark, drop };

/// Owns the MSER instance and scratch buffers; one per thread.
class LabelDetector {
 public:
  explicit LabelDetector(const DetectionOptions& options, MserRegions regions = MserRegions::bright,
                         RegionCutCorners region_cuts = RegionCutCorners::mark);
  /// gray: CV_8UC1. Corners are pixel-accurate here (refinement is a separate step).
  LabelDetections detect(const cv::Mat& gray);

 private:
  DetectionOptions options_;
  RegionCutCorners region_cuts_;
  cv::Ptr<cv::MSER> mser_;
  cv::Mat small_;
  cv::Mat roi_mask_;
  cv::Mat close_kernel_;
};

/// cornerSubPix on the real corners of each quad (the reconstructed corner of a cut-corner label
/// is the intersection of its refined neighbouring sides). Used when the edge refiner is off.
void refine_corners_subpix(const cv::Mat& gray, LabelQuad& quad, double window_px);

/// Intersection of the lines (a0,a1) and (b0,b1); false when they are (nearly) parallel.
bool intersect_lines(const cv::Point2d& a0, const cv::Point2d& a1, const cv::Point2d& b0,
                     const cv::Point2d& b1, cv::Point2d& out);

/// How much print the quad carries: (98th - 2nd percentile) / 98th percentile of the grey inside
/// the quad shrunk toward its centre by a fifth (clear of the outline's blur); 0 for a quad under
/// 16 px. Dark print on paper gives 0.35 and more; plain cardboard, whose texture varies its grey
/// by a tenth or two, 0.1-0.2.
double print_spread(const cv::Mat& gray, const std::array<cv::Point2d, 4>& corners_px);

/// Shoelace area of four corners (px²): positive clockwise on screen (y down), as the detector
/// orders them.
double polygon_area(const std::array<cv::Point2d, 4>& corners_px);

/// True when every corner lies at least margin_px inside the image.
bool quad_inside(const std::array<cv::Point2d, 4>& corners_px, cv::Size size, double margin_px);

}  // namespace labelpose
