// SPDX-License-Identifier: Apache-2.0
// Validation of the pipeline options and the names of their enums.
#include "pipeline/pipeline_options.hpp"

#include <cmath>
#include <sstream>

namespace labelpose {
namespace {

std::string key(std::string_view section, std::string_view field) {
  return "pipeline." + std::string(section) + "." + std::string(field);
}

template <typename T>
Status out_of_range(const std::string& name, T value, std::string_view expected) {
  std::ostringstream s;
  s << name << ": " << value << " is out of range (expected " << expected << ")";
  return Status::Fail(s.str());
}

}  // namespace

std::string_view to_string(PipelineMethod method) {
  switch (method) {
    case PipelineMethod::fast:
      return "fast";
    case PipelineMethod::paper:
      return "paper";
  }
  return "fast";
}

std::string_view to_string(BestLabelStrategy strategy) {
  switch (strategy) {
    case BestLabelStrategy::most_matches:
      return "most_matches";
    case BestLabelStrategy::nearest:
      return "nearest";
    case BestLabelStrategy::highest:
      return "highest";
    case BestLabelStrategy::least_tilt:
      return "least_tilt";
  }
  return "most_matches";
}

std::optional<PipelineMethod> parse_pipeline_method(std::string_view text) {
  if (text == "fast") return PipelineMethod::fast;
  if (text == "paper") return PipelineMethod::paper;
  return std::nullopt;
}

std::optional<BestLabelStrategy> parse_best_label_strategy(std::string_view text) {
  for (auto s : {BestLabelStrategy::most_matches, BestLabelStrategy::nearest,
                 BestLabelStrategy::highest, BestLabelStrategy::least_tilt}) {
    if (text == to_string(s)) return s;
  }
  return std::nullopt;
}

Status DetectionOptions::validate() const {
  const char* s = "detection";
  if (mser_delta < 1 || mser_delta > 100)
    return out_of_range(key(s, "mser_delta"), mser_delta, "1..100");
  if (mser_min_area < 16) return out_of_range(key(s, "mser_min_area"), mser_min_area, ">= 16");
  if (mser_max_area <= mser_min_area) {
    return out_of_range(key(s, "mser_max_area"), mser_max_area, "> mser_min_area");
  }
  if (!(detect_scale > 0.1 - 1e-9 && detect_scale <= 1.0)) {
    return out_of_range(key(s, "detect_scale"), detect_scale, "0.1..1");
  }
  if (!(max_aspect_ratio >= 1.0 && max_aspect_ratio <= 50)) {
    return out_of_range(key(s, "max_aspect_ratio"), max_aspect_ratio, "1..50");
  }
  if (!(rdp_epsilon > 0 && rdp_epsilon < 0.2)) {
    return out_of_range(key(s, "rdp_epsilon"), rdp_epsilon, "0 < x < 0.2 (fraction of perimeter)");
  }
  if (border_margin_px < 0 || border_margin_px > 200) {
    return out_of_range(key(s, "border_margin_px"), border_margin_px, "0..200");
  }
  if (!(min_side_px >= 3)) return out_of_range(key(s, "min_side_px"), min_side_px, ">= 3");
  if (!(min_contrast >= 0 && min_contrast < 255)) {
    return out_of_range(key(s, "min_contrast"), min_contrast, "0..255");
  }
  if (!(min_solidity > 0 && min_solidity <= 1)) {
    return out_of_range(key(s, "min_solidity"), min_solidity, "0 < x <= 1");
  }
  if (!(cut_corner_max_fraction > 0 && cut_corner_max_fraction < 1)) {
    return out_of_range(key(s, "cut_corner_max_fraction"), cut_corner_max_fraction, "0 < x < 1");
  }
  if (!(corner_window_px >= 1 && corner_window_px <= 30)) {
    return out_of_range(key(s, "corner_window_px"), corner_window_px, "1..30");
  }
  return Status::Ok();
}

Status MatchingOptions::validate() const {
  const char* s = "matching";
  if (min_features_per_label < 4) {
    return out_of_range(key(s, "min_features_per_label"), min_features_per_label, ">= 4");
  }
  if (max_features_per_label < min_features_per_label || max_features_per_label > 100000) {
    return out_of_range(key(s, "max_features_per_label"), max_features_per_label,
                        ">= min_features_per_label");
  }
  if (!(max_rotation_deg > 0 && max_rotation_deg <= 180)) {
    return out_of_range(key(s, "max_rotation_deg"), max_rotation_deg, "0 < x <= 180");
  }
  if (max_octave_difference < 0 || max_octave_difference > 8) {
    return out_of_range(key(s, "max_octave_difference"), max_octave_difference, "0..8");
  }
  if (!(ratio > 0 && ratio <= 1)) return out_of_range(key(s, "ratio"), ratio, "0 < x <= 1");
  if (!(epipolar_threshold_px > 0 && epipolar_threshold_px < 100)) {
    return out_of_range(key(s, "epipolar_threshold_px"), epipolar_threshold_px, "0 < x < 100");
  }
  if (min_label_matches < 3) {
    return out_of_range(key(s, "min_label_matches"), min_label_matches, ">= 3");
  }
  if (roi_margin_px < 0 || roi_margin_px > 200) {
    return out_of_range(key(s, "roi_margin_px"), roi_margin_px, "0..200");
  }
  if (!(centroid_band_px > 0))
    return out_of_range(key(s, "centroid_band_px"), centroid_band_px, "> 0");
  if (!(feature_scale >= 0.25 && feature_scale <= 1))
    return out_of_range(key(s, "feature_scale"), feature_scale, "0.25..1");
  return Status::Ok();
}

Status ReconstructionOptions::validate() const {
  const char* s = "reconstruction";
  if (!(plane_inlier_sigma >= 1 && plane_inlier_sigma <= 20)) {
    return out_of_range(key(s, "plane_inlier_sigma"), plane_inlier_sigma, "1..20");
  }
  if (ransac_iterations < 1 || ransac_iterations > 100000) {
    return out_of_range(key(s, "ransac_iterations"), ransac_iterations, "1..100000");
  }
  if (min_plane_points < 3)
    return out_of_range(key(s, "min_plane_points"), min_plane_points, ">= 3");
  if (!(corner_weight >= 0 && corner_weight <= 1e6)) {
    return out_of_range(key(s, "corner_weight"), corner_weight, "0..1e6");
  }
  if (!(max_corner_transfer_px > 0)) {
    return out_of_range(key(s, "max_corner_transfer_px"), max_corner_transfer_px, "> 0");
  }
  if (!(min_print_spread >= 0 && min_print_spread < 1)) {
    return out_of_range(key(s, "min_print_spread"), min_print_spread, "[0, 1)");
  }
  return Status::Ok();
}

Status RefineOptions::validate() const { return Status::Ok(); }

Status PipelineOptions::validate() const {
  if (auto st = detection.validate(); !st) return st;
  if (auto st = matching.validate(); !st) return st;
  if (auto st = reconstruction.validate(); !st) return st;
  if (auto st = refine.validate(); !st) return st;
  const double up = cv::norm(up_axis);
  if (!std::isfinite(up) || up < 1e-9) {
    return Status::Fail("pipeline.up_axis: must be a non-zero [x, y, z] vector");
  }
  if (threads < 1 || threads > 64)
    return out_of_range(std::string("pipeline.threads"), threads, "1..64");
  return Status::Ok();
}

PipelineOptions PipelineOptions::paper() {
  PipelineOptions o;
  o.method = PipelineMethod::paper;
  o.detection.detect_scale = 1.0;
  o.matching.epipolar_threshold_px = std::sqrt(0.75);  // the paper's ε < 0.75 px²
  o.reconstruction.corner_weight = 0;
  o.refine.edges = false;
  o.refine.photometric = false;
  o.matching.feature_scale = 1.0;
  o.threads = 1;
  return o;
}

}  // namespace labelpose
