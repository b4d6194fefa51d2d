// SPDX-License-Identifier: Apache-2.0
// The warm-up pair: the pipeline finds its four labels, so a daemon's warm-up runs every stage.
#include <catch2/catch.hpp>

#include "pipeline/pipeline.hpp"
#include "pipeline/warm_up.hpp"
#include "tests/support/scene_renderer.hpp"

using namespace labelpose;
using namespace labelpose::testing;

TEST_CASE("warm-up pair: four labels the pipeline finds, in both geometries and a wide lens",
          "[pipeline]") {
  RigGeometry wide = RigGeometry::paper();
  wide.k1 = -0.28;
  wide.k2 = 0.11;
  for (const RigGeometry& rig : {RigGeometry::paper(), RigGeometry::close(), wide}) {
    const StereoCalibration calib = rig.calibration();
    const auto [left, right] = warm_up_pair(calib);
    REQUIRE(left.size() == cv::Size(calib.image_width, calib.image_height));
    REQUIRE(right.size() == left.size());
    auto pipeline = Pipeline::create(calib, PipelineOptions{});
    REQUIRE(pipeline.ok());
    const PipelineResult r = pipeline->run(left, right);
    INFO("baseline " << calib.baseline_mm() << " mm, k1 " << rig.k1 << ": " << r.message);
    REQUIRE(r.ok);
    CHECK(r.labels.size() == kWarmUpLabels);
  }
}

TEST_CASE("warm-up pair: nothing without an image size in the calibration", "[pipeline]") {
  StereoCalibration calib = RigGeometry::paper().calibration();
  calib.image_width = 0;
  calib.image_height = 0;
  const auto [left, right] = warm_up_pair(calib);
  CHECK(left.empty());
  CHECK(right.empty());
}
