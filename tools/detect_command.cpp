// SPDX-License-Identifier: Apache-2.0
// `labelpose detect`: run the pose pipeline on one stereo pair from files.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "config/pipeline_file.hpp"
#include "drivers/image_codecs.hpp"
#include "pipeline/annotate.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/result_json.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {
namespace {

constexpr const char* kUsage =
    "usage: labelpose detect --calib CALIB.yaml --left L.png --right R.png [--config "
    "pipeline.yaml]\n"
    "                        [--method fast|paper] [--json OUT.json|-] [--annotate OUT.png]\n"
    "  --config: a YAML file with a `pipeline:` section (same keys as labelposed's config).\n"
    "  --json -: the JSON result on stdout instead of the one-line-per-label summary.\n"
    "  Exit: 0 ran (also with zero labels), 2 bad input.\n";

int fail(const std::string& message) {
  std::fprintf(stderr, "labelpose detect: %s\n", message.c_str());
  return 2;
}

// Why the `which` image at `path` was not read, in one line.
std::string read_failure(const std::string& path, const char* which, const std::string& why) {
  return std::string(which) + " image " + path + ": " +
         (std::filesystem::is_regular_file(path) ? why : "no such file");
}

void print_summary(const PipelineResult& r) {
  std::printf(
      "%zu label%s (left %d, right %d candidates), %.1f ms (detect %.1f, match %.1f, "
      "reconstruct %.1f, refine %.1f)\n",
      r.labels.size(), r.labels.size() == 1 ? "" : "s", r.left_candidates, r.right_candidates,
      r.timing.total_ms, r.timing.detect_ms, r.timing.match_ms, r.timing.reconstruct_ms,
      r.timing.refine_ms);
  // The cameras' focus, as the outlines show it: a technician setting up the rig compares these.
  if (r.left_blur_px > 0 && r.right_blur_px > 0) {
    std::printf("edge blur: left %.2f px, right %.2f px%s\n", r.left_blur_px, r.right_blur_px,
                r.blur_matched
                    ? (r.left_blur_px < r.right_blur_px ? " (left image smoothed to the right's)"
                                                        : " (right image smoothed to the left's)")
                    : "");
  }
  for (size_t i = 0; i < r.labels.size(); ++i) {
    const LabelPose& l = r.labels[i];
    std::printf(
        "%s%zu: centroid [%.1f %.1f %.1f] mm  normal [%.3f %.3f %.3f]  size %.1f x %.1f mm"
        "  matches %d  rms %.2f mm%s\n",
        static_cast<int>(i) == r.best ? "*" : " ", i, l.centroid_mm[0], l.centroid_mm[1],
        l.centroid_mm[2], l.z_axis[0], l.z_axis[1], l.z_axis[2], l.long_side_mm, l.short_side_mm,
        l.matches, l.plane_rms_mm, l.cut_corner ? "  cut corner" : "");
  }
  // Why an outline the technician sees in the left image is not a label above.
  for (const auto& d : r.dropped) {
    std::printf("  dropped at (%.0f, %.0f) px left: %s\n", d.centroid_left_px.x,
                d.centroid_left_px.y, d.reason.c_str());
  }
}

}  // namespace

int detect_command(const Args& args) {
  std::string calib_path, left_path, right_path, config_path, json_path, annotate_path, method;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& k = args[i];
    if (k == "--help" || k == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (i + 1 >= args.size()) {
      std::fputs(kUsage, stderr);
      return fail(k.rfind("--", 0) == 0 ? k + ": missing value"
                                        : "unexpected argument '" + k + "'");
    }
    const std::string& v = args[++i];
    if (k == "--calib") {
      calib_path = v;
    } else if (k == "--left") {
      left_path = v;
    } else if (k == "--right") {
      right_path = v;
    } else if (k == "--config") {
      config_path = v;
    } else if (k == "--json") {
      json_path = v;
    } else if (k == "--annotate") {
      annotate_path = v;
    } else if (k == "--method") {
      method = v;
    } else {
      std::fputs(kUsage, stderr);
      return fail("unknown option '" + k + "'");
    }
  }
  if (calib_path.empty() || left_path.empty() || right_path.empty()) {
    std::fputs(kUsage, stderr);
    return fail("--calib, --left and --right are required");
  }
  auto calib = load_stereo_calibration(calib_path);
  if (!calib) return fail(calib.error());

  PipelineOptions options;
  if (!method.empty()) {
    const auto m = parse_pipeline_method(method);
    if (!m) return fail("--method: '" + method + "' is not fast or paper");
    if (*m == PipelineMethod::paper) options = PipelineOptions::paper();
  }
  if (!config_path.empty()) {
    auto loaded = config::load_pipeline_file(config_path, options);
    if (!loaded) return fail(loaded.error());
    options = *loaded;
    // --method wins over the file: it is the explicit shortcut on this command line.
    if (method == "paper") {
      const PipelineOptions paper = PipelineOptions::paper();
      options.method = paper.method;
      options.detection.detect_scale = paper.detection.detect_scale;
      options.refine = paper.refine;
    } else if (method == "fast") {
      options.method = PipelineMethod::fast;
    }
  }

  // Read as the files driver reads a pair (the header's size checked before decoding, both at
  // once).
  const drivers::ImageFilePair images =
      drivers::read_image_file_pair(left_path, right_path, cv::IMREAD_GRAYSCALE);
  if (images.left.empty()) return fail(read_failure(left_path, "left", images.left_why));
  if (images.right.empty()) return fail(read_failure(right_path, "right", images.right_why));
  const cv::Mat& left = images.left;
  const cv::Mat& right = images.right;
  if (auto st = check_image_size(*calib, left.cols, left.rows); !st) {
    return fail("left image " + left_path + ": " + st.error());
  }
  if (auto st = check_image_size(*calib, right.cols, right.rows); !st) {
    return fail("right image " + right_path + ": " + st.error());
  }

  auto pipeline = Pipeline::create(*calib, options);
  if (!pipeline) return fail(pipeline.error());
  const PipelineResult result = pipeline->run(left, right);
  if (!result.ok) return fail(result.message);

  if (json_path == "-") {
    std::printf("%s\n", to_json(result).c_str());
  } else {
    print_summary(result);
    if (!json_path.empty()) {
      std::ofstream out(json_path);
      out << to_json(result) << "\n";
      if (!out) return fail("--json " + json_path + ": cannot write");
    }
  }
  if (!annotate_path.empty()) {
    const cv::Mat img = annotate(left, right, result, *calib);
    std::string why;
    if (!drivers::write_image_file(annotate_path, img, why)) return fail("--annotate " + why);
  }
  return 0;
}

}  // namespace labelpose::tools
