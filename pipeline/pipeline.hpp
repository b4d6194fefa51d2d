// SPDX-License-Identifier: Apache-2.0
// The pose pipeline: one stereo pair in, the pose of every fully visible label out.
#pragma once

#include <memory>
#include <opencv2/core.hpp>

#include "pipeline/label_pose.hpp"
#include "pipeline/pipeline_options.hpp"
#include "pipeline/result.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// Detection → matching → reconstruction → pose → best label, for one calibrated rig.
/// Reusable across calls: keep one per worker thread; run() reuses its buffers. Not thread-safe:
/// call run() from one thread at a time (it uses `options.threads` workers internally).
class Pipeline {
 public:
  /// Validates calibration and options; the error names the bad key.
  static Result<Pipeline> create(const StereoCalibration& calib, const PipelineOptions& options);

  Pipeline(Pipeline&&) noexcept;
  Pipeline& operator=(Pipeline&&) noexcept;
  ~Pipeline();

  /// Never throws. `left`/`right`: CV_8UC1 or CV_8UC3 (BGR), the calibration's image size.
  /// Bad input gives ok=false with a message; zero labels is ok=true.
  PipelineResult run(const cv::Mat& left, const cv::Mat& right);

  [[nodiscard]] const StereoCalibration& calibration() const;
  [[nodiscard]] const PipelineOptions& options() const;

 private:
  struct Impl;
  explicit Pipeline(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace labelpose
