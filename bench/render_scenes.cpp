// SPDX-License-Identifier: Apache-2.0
// Writes rendered stereo scenes to disk (left.png, right.png, truth.json, calib.yaml) for demos
// and for running `labelpose detect` on images with known truth.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "pipeline/stereo_calibration.hpp"
#include "tests/support/scene_renderer.hpp"

using namespace labelpose;
using namespace labelpose::testing;
namespace fs = std::filesystem;

namespace {

nlohmann::json vec(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }
nlohmann::json px(const cv::Point2d& p) { return {p.x, p.y}; }

// Same field names as pipeline/result_json.hpp so truth and measurement compare key by key.
nlohmann::json truth_json(const Scene& scene, std::uint64_t seed, const std::string& geometry) {
  nlohmann::json labels = nlohmann::json::array();
  for (const auto& t : scene.labels) {
    const auto& p = t.pose;
    nlohmann::json l;
    l["centroid_mm"] = vec(p.centroid_mm);
    l["x_axis"] = vec(p.x_axis);
    l["y_axis"] = vec(p.y_axis);
    l["z_axis"] = vec(p.z_axis);
    for (int i = 0; i < 4; ++i) {
      l["corners_mm"].push_back(vec(p.corners_mm[i]));
      l["corners_left_px"].push_back(px(p.corners_left_px[i]));
      l["corners_right_px"].push_back(px(p.corners_right_px[i]));
    }
    l["size_mm"] = {p.long_side_mm, p.short_side_mm};
    l["cut_corner"] = p.cut_corner;
    l["cut_corner_index"] = t.cut_corner_index;
    l["fully_visible"] = t.fully_visible;
    l["hidden_px"] = {t.occluded_px_left, t.occluded_px_right};
    labels.push_back(l);
  }
  const auto& o = scene.options;
  return {{"seed", seed},
          {"geometry", geometry},
          {"rig",
           {{"width", scene.rig.width},
            {"height", scene.rig.height},
            {"focal_px", scene.rig.focal_px},
            {"baseline_mm", scene.rig.baseline_mm},
            {"distance_mm", {scene.rig.distance_min_mm, scene.rig.distance_max_mm}}}},
          {"photometry",
           {{"noise_sigma", o.noise_sigma},
            {"blur_sigma", {o.blur_sigma_left, o.blur_sigma_right}},
            {"gain_right", o.gain_right},
            {"offset_right", o.offset_right}}},
          {"frame", "left camera, mm; pixels are raw (distorted) image coordinates"},
          {"labels", labels}};
}

int usage() {
  std::fprintf(
      stderr,
      "usage: render_scenes --out DIR [--count N] [--seed S] [--geometry paper|close|mid]\n"
      "  writes DIR/calib.yaml and DIR/scene_000.../{left.png,right.png,truth.json}\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out, geometry = "paper";
  int count = 4;
  std::uint64_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (i + 1 >= argc) return usage();
    const std::string v = argv[++i];
    if (k == "--out")
      out = v;
    else if (k == "--count")
      count = std::atoi(v.c_str());
    else if (k == "--seed")
      seed = std::strtoull(v.c_str(), nullptr, 10);
    else if (k == "--geometry")
      geometry = v;
    else
      return usage();
  }
  if (out.empty() || count < 1) return usage();
  RigGeometry rig;
  if (geometry == "paper") {
    rig = RigGeometry::paper();
  } else if (geometry == "close") {
    rig = RigGeometry::close();
  } else if (geometry == "mid") {  // a bin seen from about a metre with a 75 mm baseline
    rig.baseline_mm = 75;
    rig.distance_min_mm = 950;
    rig.distance_max_mm = 1250;
  } else {
    return usage();
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  const StereoCalibration calib = rig.calibration();
  if (const Status s = save_stereo_calibration(calib, (fs::path(out) / "calib.yaml").string());
      !s.ok()) {
    std::fprintf(stderr, "render_scenes: %s\n", s.error().c_str());
    return 1;
  }
  for (int i = 0; i < count; ++i) {
    const std::uint64_t scene_seed = seed + static_cast<std::uint64_t>(i);
    const Scene scene = render_scene(rig, SceneOptions{}, scene_seed);
    char name[32];
    std::snprintf(name, sizeof name, "scene_%03d", i);
    const fs::path dir = fs::path(out) / name;
    fs::create_directories(dir, ec);
    const std::vector<int> png{cv::IMWRITE_PNG_COMPRESSION, 9};
    if (!cv::imwrite((dir / "left.png").string(), scene.left, png) ||
        !cv::imwrite((dir / "right.png").string(), scene.right, png)) {
      std::fprintf(stderr, "render_scenes: cannot write images in %s\n", dir.c_str());
      return 1;
    }
    std::ofstream((dir / "truth.json").string())
        << truth_json(scene, scene_seed, geometry).dump(1) << "\n";
    int visible = 0;
    for (const auto& t : scene.labels) visible += t.fully_visible ? 1 : 0;
    std::printf("%s: %zu labels, %d fully visible\n", dir.c_str(), scene.labels.size(), visible);
  }
  return 0;
}
