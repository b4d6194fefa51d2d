// SPDX-License-Identifier: Apache-2.0
// JSON form of a PipelineResult, as printed by `labelpose detect --json` and served by the daemon.
#pragma once

#include <string>

#include "pipeline/label_pose.hpp"

namespace labelpose {

/// {"labels":[{"centroid_mm":[x,y,z],"x_axis":[..],"y_axis":[..],"z_axis":[..],
///   "corners_mm":[[x,y,z]x4],"corners_left_px":[[u,v]x4],"corners_right_px":[[u,v]x4],
///   "size_mm":[long,short],"matches":n,"plane_rms_mm":r,"cut_corner":bool,"score":s}],
///  "best":i,"timing_ms":{"detect":..,"match":..,"reconstruct":..,"refine":..,"total":..},
///  "ok":bool,"message":"..","left_candidates":n,"right_candidates":n,"recovered_labels":n,
///  "edge_blur_px":{"left":b,"right":b,"matched":bool}}
/// 3D in the left camera frame (mm); pixels are raw (distorted) image coordinates.
std::string to_json(const PipelineResult& result);

}  // namespace labelpose
