// SPDX-License-Identifier: Apache-2.0
// `labelpose grab` end to end: record pairs from two GigE fakes, replay them with the files driver.
#include <catch2/catch.hpp>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "drivers/file_source.hpp"
#include "fake_cameras.hpp"
#include "temp_dir.hpp"

namespace ld = labelpose::drivers;
namespace lt = labelpose::test;
using namespace std::chrono_literals;

namespace {

const std::string kLabelpose = LABELPOSE_BINARY_DIR "/bin/labelpose";

int run(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE(
    "grab command: lists the cameras and records pairs with metadata that the files driver "
    "replays") {
  INFO("needs " << kLabelpose << ": build the labelpose target first");
  REQUIRE(std::filesystem::exists(kLabelpose));
  REQUIRE(lt::enter_private_network().empty());
  lt::FakeCameraProcess left(lt::kLeftAddress, "GL01");
  lt::FakeCameraProcess right(lt::kRightAddress, "GR01");
  REQUIRE(left.start().empty());
  REQUIRE(right.start().empty());
  lt::TempDir dir;
  // `labelpose cameras` lists both fakes with the values the config takes.
  REQUIRE(run(kLabelpose + " cameras > " + dir.str("cameras.txt")) == 0);
  const std::string listing = slurp(dir.str("cameras.txt"));
  CHECK_THAT(listing, Catch::Contains("GL01") && Catch::Contains("127.0.0.2"));
  CHECK_THAT(listing, Catch::Contains("GR01") && Catch::Contains("127.0.0.3"));
  CHECK_THAT(listing, Catch::Contains("GigEVision"));
  const std::string config = dir.str("grab.yaml");
  std::ofstream(config) << "calibration: " << dir.str("calib.yaml") << "\n"
                        << "cameras:\n  driver: aravis\n"
                        << "  left: {address: 127.0.0.2, exposure_us: 5000, region: {width: 160, "
                           "height: 120}}\n"
                        << "  right: {address: 127.0.0.3, exposure_us: 6000, region: {width: "
                           "160, height: 120}}\n";
  const std::string out = dir.str("out");
  REQUIRE(run(kLabelpose + " grab --config " + config + " --out " + out +
              " --count 3 > /dev/null") == 0);
  for (const char* stem : {"0000", "0001", "0002"}) {
    const cv::Mat l = cv::imread(out + "/" + stem + "_left.png", cv::IMREAD_UNCHANGED);
    CHECK(l.size() == cv::Size(160, 120));
    const std::string meta = slurp(out + "/" + stem + ".json");
    CHECK_THAT(meta, Catch::Contains("\"frame_id\":"));
    CHECK_THAT(meta, Catch::Contains("\"exposure_us\":5000"));
    CHECK_THAT(meta, Catch::Contains("\"exposure_us\":6000"));
  }
  CHECK_FALSE(std::filesystem::exists(out + "/0003_left.png"));

  // The recording replays, pair for pair, through the files driver.
  ld::FileSourceOptions replay;
  replay.directory = out;
  replay.loop = false;
  ld::FileSource source(replay);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  for (int k = 0; k < 3; ++k) {
    auto r = source.grab(100ms);
    REQUIRE(std::holds_alternative<ld::StereoFrame>(r));
    CHECK(std::get<ld::StereoFrame>(r).right.image.size() == cv::Size(160, 120));
  }
  CHECK(std::holds_alternative<ld::GrabError>(source.grab(100ms)));

  // A camera that is not there: exit code 1 and a message naming the key, quickly.
  std::ofstream(config) << "calibration: x\ncameras:\n  driver: aravis\n"
                        << "  left: {serial: NOPE}\n  right: {address: 127.0.0.3}\n";
  CHECK(run(kLabelpose + " grab --config " + config + " --out " + out + " 2> " +
            dir.str("err.txt")) == 1);
  CHECK_THAT(slurp(dir.str("err.txt")), Catch::Contains("cameras.left.serial"));
  CHECK(run(kLabelpose + " grab --out " + out + " 2> /dev/null") == 2);
}
