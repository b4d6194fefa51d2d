// SPDX-License-Identifier: Apache-2.0
// PipelineResult → JSON with nlohmann-json.
#include "pipeline/result_json.hpp"

#include <nlohmann/json.hpp>

namespace labelpose {
namespace {

nlohmann::json vec3(const cv::Vec3d& v) { return nlohmann::json::array({v[0], v[1], v[2]}); }

}  // namespace

std::string to_json(const PipelineResult& r) {
  nlohmann::json labels = nlohmann::json::array();
  for (const auto& l : r.labels) {
    nlohmann::json corners = nlohmann::json::array(), left = nlohmann::json::array(),
                   right = nlohmann::json::array();
    for (int k = 0; k < 4; ++k) {
      corners.push_back(vec3(l.corners_mm[k]));
      left.push_back({l.corners_left_px[k].x, l.corners_left_px[k].y});
      right.push_back({l.corners_right_px[k].x, l.corners_right_px[k].y});
    }
    labels.push_back({{"centroid_mm", vec3(l.centroid_mm)},
                      {"x_axis", vec3(l.x_axis)},
                      {"y_axis", vec3(l.y_axis)},
                      {"z_axis", vec3(l.z_axis)},
                      {"corners_mm", corners},
                      {"corners_left_px", left},
                      {"corners_right_px", right},
                      {"size_mm", {l.long_side_mm, l.short_side_mm}},
                      {"matches", l.matches},
                      {"plane_rms_mm", l.plane_rms_mm},
                      {"cut_corner", l.cut_corner},
                      {"score", l.score}});
  }
  nlohmann::json j = {
      {"labels", labels},
      {"best", r.best},
      {"timing_ms",
       {{"detect", r.timing.detect_ms},
        {"match", r.timing.match_ms},
        {"reconstruct", r.timing.reconstruct_ms},
        {"refine", r.timing.refine_ms},
        {"total", r.timing.total_ms}}},
      {"ok", r.ok},
      {"message", r.message},
      {"left_candidates", r.left_candidates},
      {"right_candidates", r.right_candidates},
      {"recovered_labels", r.recovered_labels},
      {"edge_blur_px",
       {{"left", r.left_blur_px}, {"right", r.right_blur_px}, {"matched", r.blur_matched}}}};
  return j.dump();
}

}  // namespace labelpose
