// SPDX-License-Identifier: Apache-2.0
// `labelpose calibrate`, `check-calib`, `handeye` and `detect` run as a technician would: real
// pairs, rendered hand-eye captures, and each kind of bad input ending in one stderr line and
// exit 2.
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pipeline/rigid_transform.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "tests/support/chessboard_renderer.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kData = LABELPOSE_SHARED_DIR "/data/opencv-stereo-calib";
const std::string kBinary = LABELPOSE_BINARY_DIR "/bin/labelpose";

struct Run {
  int exit_code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A fresh directory per test case, removed at the end.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() /
             ("labelpose_cli_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  [[nodiscard]] std::string operator/(const std::string& f) const { return (path / f).string(); }
};

// `env`: variable assignments for the shell to put before the command ("LD_DEBUG=files ");
// `binary`: the program to run.
Run run(const TempDir& dir, const std::string& args, const std::string& env = "",
        const std::string& binary = kBinary) {
  const auto out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = env + binary + " " + args + " >" + out + " 2>" + err;
  const int status = std::system(cmd.c_str());
  Run r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

int lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

void copy_pair(const std::string& id, const TempDir& dir) {
  fs::copy_file(kData + "/left" + id + ".jpg", dir / ("left" + id + ".jpg"));
  fs::copy_file(kData + "/right" + id + ".jpg", dir / ("right" + id + ".jpg"));
}

void blank_pair(const std::string& id, const TempDir& dir) {
  const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(128));
  cv::imwrite(dir / ("left" + id + ".png"), grey);
  cv::imwrite(dir / ("right" + id + ".png"), grey);
}

std::string calibrate_args(const TempDir& dir, const std::string& ext = "jpg") {
  return "calibrate --board 9x6 --square-mm 25 --left '" + (dir / ("left*." + ext)) +
         "' --right '" + (dir / ("right*." + ext)) + "' --out " + (dir / "calib.yaml");
}

}  // namespace

TEST_CASE("calibrate on the real pairs writes the calibration, report and annotated pairs") {
  TempDir dir("calibrate");
  const auto r =
      run(dir, "calibrate --board 9x6 --square-mm 25 --left '" + kData + "/left*.jpg' --right '" +
                   kData + "/right*.jpg' --out " + (dir / "calib.yaml") + " --report " +
                   (dir / "report.json") + " --annotate " + (dir / "annotated"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("[13/13]") != std::string::npos);
  CHECK(r.out.find("baseline") != std::string::npos);
  auto calib = labelpose::load_stereo_calibration(dir / "calib.yaml");
  REQUIRE(calib.ok());
  CHECK(calib->baseline_mm() / 25.0 == Approx(3.34).margin(0.02));
  const auto report = nlohmann::json::parse(slurp(dir / "report.json"));
  CHECK(report["pairs_used"] == 13);
  CHECK(report["views"].size() == 13);
  CHECK(report["rms_px"].get<double>() < 0.22);
  CHECK(report["epipolar_mean_px"].get<double>() < 0.12);
  int images = 0;
  for (const auto& e : fs::directory_iterator(dir.path / "annotated")) {
    const cv::Mat img = cv::imread(e.path().string());
    CHECK(img.cols == 1280);
    CHECK(img.rows == 960);
    ++images;
  }
  CHECK(images == 13);

  // check-calib: a pair of the set passes; the same file with R bumped by 0.5 deg fails (exit 1).
  const std::string check = "check-calib --board 9x6 --square-mm 25 --left " + kData +
                            "/left07.jpg --right " + kData + "/right07.jpg --calib ";
  const auto ok = run(dir, check + (dir / "calib.yaml"));
  INFO(ok.out << ok.err);
  CHECK(ok.exit_code == 0);
  CHECK(ok.out.find("calibration OK") != std::string::npos);
  auto bumped = *calib;
  cv::Matx33d bump;
  cv::Rodrigues(cv::Vec3d(0.5 * CV_PI / 180, 0, 0), bump);
  bumped.R = bump * bumped.R;
  REQUIRE(labelpose::save_stereo_calibration(bumped, dir / "bumped.yaml").ok());
  const auto bad = run(dir, check + (dir / "bumped.yaml"));
  INFO(bad.out << bad.err);
  CHECK(bad.exit_code == 1);
  CHECK(bad.out.find("recalibrate") != std::string::npos);
}

TEST_CASE("calibrate refuses bad input with one line on stderr and exit 2") {
  SECTION("no board anywhere") {
    TempDir dir("noboard");
    for (auto id : {"1", "2", "3"}) blank_pair(id, dir);
    const auto r = run(dir, calibrate_args(dir, "png"));
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find("no 9x6 chessboard found in any of the 3 pairs") != std::string::npos);
    CHECK(lines(r.out) == 3);  // a progress line per pair
    CHECK_FALSE(fs::exists(dir / "calib.yaml"));
  }
  SECTION("fewer than 3 good pairs") {
    TempDir dir("fewpairs");
    copy_pair("01", dir);
    copy_pair("02", dir);
    const cv::Mat grey(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
    cv::imwrite(dir / "left03.jpg", grey);
    fs::copy_file(kData + "/right03.jpg", dir / "right03.jpg");
    const auto r = run(dir, calibrate_args(dir));
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find("only 2 of 3 pairs") != std::string::npos);
    CHECK(r.out.find("skipped, board not found in the left image") != std::string::npos);
  }
  SECTION("mismatched image sizes") {
    TempDir dir("sizes");
    for (auto id : {"01", "02", "03"}) copy_pair(id, dir);
    cv::Mat big;
    cv::resize(cv::imread(kData + "/right02.jpg"), big, cv::Size(800, 600));
    fs::remove(dir / "right02.jpg");
    cv::imwrite(dir / "right02.jpg", big);
    const auto r = run(dir, calibrate_args(dir));
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find("right02.jpg: image size 800x600") != std::string::npos);
  }
  SECTION("an unreadable file") {
    TempDir dir("unreadable");
    for (auto id : {"01", "02", "03"}) copy_pair(id, dir);
    fs::remove(dir / "left02.jpg");
    std::ofstream(dir / "left02.jpg") << "not an image\n";
    const auto r = run(dir, calibrate_args(dir));
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find("left02.jpg: cannot read image") != std::string::npos);
    CHECK(r.err.find("not PNG, JPEG, TIFF, BMP or PNM") != std::string::npos);
  }
  SECTION("an image whose header claims 30000 x 30000 pixels") {
    TempDir dir("huge");
    for (auto id : {"01", "02", "03"}) copy_pair(id, dir);
    // A real JPEG with its frame header's height and width rewritten.
    std::ifstream in(kData + "/left02.jpg", std::ios::binary);
    std::vector<char> jpg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::size_t sof = 2;
    while (sof + 8 < jpg.size() && !(static_cast<unsigned char>(jpg[sof]) == 0xFF &&
                                     (static_cast<unsigned char>(jpg[sof + 1]) & 0xFC) == 0xC0))
      ++sof;
    REQUIRE(sof + 8 < jpg.size());
    for (const std::size_t at : {sof + 5, sof + 7}) jpg[at] = 0x75, jpg[at + 1] = 0x30;
    std::ofstream(dir / "left02.jpg", std::ios::binary | std::ios::trunc)
        .write(jpg.data(), static_cast<std::streamsize>(jpg.size()));
    const auto r = run(dir, calibrate_args(dir));
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find("left02.jpg: cannot read image: its JPEG header says 30000 x 30000") !=
          std::string::npos);
  }
  SECTION("globs that match nothing or unequal counts, and bad options") {
    TempDir dir("globs");
    copy_pair("01", dir);
    fs::copy_file(kData + "/left02.jpg", dir / "left02.jpg");
    auto r = run(dir, calibrate_args(dir));
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("--left matches 2 files but --right matches 1") != std::string::npos);
    r = run(dir, "calibrate --board 9x6 --square-mm 25 --left '" + (dir / "none*.jpg") +
                     "' --right x --out y");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("matches no file") != std::string::npos);
    r = run(dir, "calibrate --board 9by6 --square-mm 25 --left a --right b --out c");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("COLSxROWS") != std::string::npos);
    // A file the daemon could not read back (cv::FileStorage writes XML for .xml).
    r = run(dir, "calibrate --board 9x6 --square-mm 25 --left a --right b --out calib.xml");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("--out calib.xml: XML and compressed files are not read back") !=
          std::string::npos);
  }
}

TEST_CASE("detect and check-calib refuse a bad image with one line naming it and exit 2") {
  TempDir dir("bad_images");
  const std::string sample = LABELPOSE_SOURCE_DIR "/data/sample";
  // A real PNG whose header claims 30000 x 30000 pixels (IHDR width and height rewritten), and a
  // file that is no image at all.
  std::vector<std::uint8_t> png;
  REQUIRE(cv::imencode(".png", cv::Mat(48, 64, CV_8UC1, cv::Scalar(200)), png));
  for (const std::size_t at : {16u, 20u}) {
    png[at] = 0, png[at + 1] = 0, png[at + 2] = 0x75, png[at + 3] = 0x30;  // 30000, big-endian
  }
  std::ofstream(dir / "huge.png", std::ios::binary)
      .write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  std::ofstream(dir / "text.png") << "not an image\n";
  const std::string right = sample + "/scene_000/right.png";
  for (const auto& [name, says] :
       {std::pair{"huge.png", "its PNG header says 30000 x 30000 pixels"},
        std::pair{"text.png", "is not PNG, JPEG, TIFF, BMP or PNM"}}) {
    INFO(name);
    auto r = run(dir, "detect --calib " + sample + "/calib.yaml --left " + (dir / name) +
                          " --right " + right);
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find(dir / name) != std::string::npos);
    CHECK(r.err.find(says) != std::string::npos);
    r = run(dir, "check-calib --board 9x6 --square-mm 25 --calib " + sample + "/calib.yaml" +
                     " --left " + (dir / name) + " --right " + right);
    CHECK(r.exit_code == 2);
    CHECK(lines(r.err) == 1);
    CHECK(r.err.find(dir / name) != std::string::npos);
    CHECK(r.err.find(says) != std::string::npos);
  }
}

TEST_CASE("detect whose output stdout cannot take says so in one line and exits 2") {
  // /dev/full refuses every write with ENOSPC, as a full disk does. The summary fits stdio's
  // buffer and fails at the final flush; the JSON is larger and fails while it is printed.
  if (!fs::exists("/dev/full")) {
    WARN("no /dev/full on this machine");
    return;
  }
  TempDir dir("full");
  const std::string sample = LABELPOSE_SOURCE_DIR "/data/sample";
  const std::string pair = " detect --calib " + sample + "/calib.yaml --left " + sample +
                           "/scene_000/left.png --right " + sample + "/scene_000/right.png";
  for (const std::string output : {"", " --json -"}) {
    INFO("output:" << output);
    const std::string cmd = kBinary + pair + output + " >/dev/full 2>" + (dir / "stderr.txt");
    const int status = std::system(cmd.c_str());
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 2);
    const std::string err = slurp(dir / "stderr.txt");
    CHECK(lines(err) == 1);
    CHECK(err.find("labelpose detect: cannot write to stdout") != std::string::npos);
  }
}

TEST_CASE("detect on PNG files loads OpenCV's image codecs only to write --annotate") {
  // The codecs link 139 libraries, ~100 ms of every start (drivers/codec_module.hpp); the
  // dynamic loader's own log (LD_DEBUG=files, on stderr) says which files a run loads.
  TempDir dir("codecs");
  const std::string sample = LABELPOSE_SOURCE_DIR "/data/sample";
  const std::string pair = "detect --calib " + sample + "/calib.yaml --left " + sample +
                           "/scene_000/left.png --right " + sample + "/scene_000/right.png";
  const std::string loader_log = "LD_DEBUG=files ";
  Run r = run(dir, pair, loader_log);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find(" labels (left ") != std::string::npos);
  CHECK(r.out.find("\nedge blur: left ") != std::string::npos);  // the cameras' focus
  CHECK(r.err.find("libpng16") != std::string::npos);            // the log is there
  CHECK(r.err.find("libopencv_imgcodecs") == std::string::npos);
  CHECK(r.err.find("liblabelpose_opencv_codecs") == std::string::npos);

  r = run(dir, pair + " --annotate " + (dir / "annotated.png"), loader_log);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("liblabelpose_opencv_codecs") != std::string::npos);
  const cv::Mat annotated = cv::imread(dir / "annotated.png", cv::IMREAD_COLOR);
  REQUIRE(!annotated.empty());
  CHECK(annotated.cols >= 1280);
}

TEST_CASE("detect without the codec module beside it: PNG still works, JPEG names the module") {
  // The program copied where no lib/labelpose/ is: an install that lost the module.
  TempDir dir("no_module");
  fs::create_directories(dir.path / "bin");
  const std::string copy = dir / "bin/labelpose";
  fs::copy_file(kBinary, copy);
  const std::string sample = LABELPOSE_SOURCE_DIR "/data/sample";
  const std::string calib = " --calib " + sample + "/calib.yaml";
  Run r = run(dir,
              "detect" + calib + " --left " + sample + "/scene_000/left.png" + " --right " +
                  sample + "/scene_000/right.png",
              "", copy);
  CHECK(r.exit_code == 0);
  CHECK(r.err.empty());
  r = run(dir,
          "detect" + calib + " --left " + kData + "/left01.jpg" + " --right " + sample +
              "/scene_000/right.png",
          "", copy);
  CHECK(r.exit_code == 2);
  CHECK(lines(r.err) == 1);
  CHECK(r.err.find(kData + "/left01.jpg") != std::string::npos);
  CHECK(r.err.find("the image codec module cannot be loaded") != std::string::npos);
  CHECK(r.err.find((dir.path / "lib/labelpose/liblabelpose_opencv_codecs.so").string()) !=
        std::string::npos);
}

TEST_CASE("handeye solves robot_from_cam from rendered captures and KUKA poses") {
  TempDir dir("handeye");
  // The rig the images are rendered through, written as the calibration handeye reads.
  labelpose::StereoCalibration rig;
  rig.M1 = {700, 0, 320, 0, 700, 240, 0, 0, 1};
  rig.M2 = {700, 0, 322, 0, 700, 238, 0, 0, 1};
  rig.D1 = (cv::Mat_<double>(1, 5) << -0.1, 0.02, 0, 0, 0);
  rig.D2 = (cv::Mat_<double>(1, 5) << -0.1, 0.02, 0, 0, 0);
  cv::Rodrigues(cv::Vec3d(0, -0.02, 0), rig.R);
  rig.T = {-80, 0, 0};
  rig.image_width = 640;
  rig.image_height = 480;
  REQUIRE(labelpose::save_stereo_calibration(rig, dir / "calib.yaml").ok());
  const labelpose::ChessboardSpec board{{9, 6}, 20};
  const labelpose::testing::ChessboardCamera left(rig.M1, rig.D1, {640, 480}),
      right(rig.M2, rig.D2, {640, 480});
  labelpose::RigidTransform robot_from_cam, flange_from_board, right_from_left{rig.R, rig.T};
  cv::Rodrigues(cv::Vec3d(CV_PI, 0, 0.3), robot_from_cam.R);  // looking down at the bin
  robot_from_cam.t_mm = {700, 100, 1200};
  cv::Rodrigues(cv::Vec3d(0, 0, 0.2), flange_from_board.R);
  flange_from_board.t_mm = {-80, -50, 15};

  const double tilts[][3] = {{0, 0, 0},     {20, 0, 10}, {-20, 0, -10}, {0, 20, 30},
                             {0, -20, -30}, {15, 15, 0}, {-15, 15, 45}, {15, -15, -45}};
  std::ofstream poses(dir / "poses.yaml");
  poses << "convention: kuka_abc\nunits: mm\nposes:\n";
  int i = 0;
  for (const auto& t : tilts) {
    labelpose::RigidTransform cam_from_board;
    cv::Rodrigues(cv::Vec3d(t[0], t[1], t[2]) * (CV_PI / 180), cam_from_board.R);
    cam_from_board.t_mm = cv::Vec3d(40, 0, 560) - cam_from_board.R * cv::Vec3d(80, 50, 0);
    const auto robot_from_flange = labelpose::compose(
        labelpose::compose(robot_from_cam, cam_from_board), flange_from_board.inverse());
    const auto abc = labelpose::rotation_to_convention(robot_from_flange.R,
                                                       labelpose::RotationConvention::kKukaABC);
    char line[256];
    std::snprintf(line, sizeof line, "  - {x: %.4f, y: %.4f, z: %.4f, a: %.5f, b: %.5f, c: %.5f}\n",
                  robot_from_flange.t_mm[0], robot_from_flange.t_mm[1], robot_from_flange.t_mm[2],
                  abc[0], abc[1], abc[2]);
    poses << line;
    const std::string id = std::to_string(10 + i++);
    cv::imwrite(dir / ("left" + id + ".png"), left.render(board, cam_from_board, 1.0, 2 * i));
    cv::imwrite(
        dir / ("right" + id + ".png"),
        right.render(board, labelpose::compose(right_from_left, cam_from_board), 1.0, 2 * i + 1));
  }
  poses.close();
  const std::string args = "handeye --calib " + (dir / "calib.yaml") + " --left '" +
                           (dir / "left*.png") + "' --right '" + (dir / "right*.png") +
                           "' --board 9x6 --square-mm 20 --out " + (dir / "robot.yaml") +
                           " --poses ";
  const auto r = run(dir, args + (dir / "poses.yaml"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  auto solved = labelpose::load_robot_from_cam(dir / "robot.yaml");
  REQUIRE(solved.ok());
  // Image noise and corner detection alone: stated tolerance 1 mm and 0.1 deg.
  CHECK(cv::norm(solved->t_mm - robot_from_cam.t_mm) < 1.0);
  CHECK(labelpose::rotation_difference_deg(solved->R, robot_from_cam.R) < 0.1);

  std::ofstream(dir / "bad.yaml") << "convention: kuka_abc\nposes:\n  - {x: 1, y: 2, z: 3, a: 0, "
                                     "b: 0}\n";
  const auto bad = run(dir, args + (dir / "bad.yaml"));
  CHECK(bad.exit_code == 2);
  CHECK(lines(bad.err) == 1);
  CHECK(bad.err.find("bad.yaml:3") != std::string::npos);
  CHECK(bad.err.find("'c'") != std::string::npos);
  std::ofstream(dir / "conv.yaml") << "convention: euler\nposes:\n  - {x: 1}\n";
  const auto conv = run(dir, args + (dir / "conv.yaml"));
  CHECK(conv.exit_code == 2);
  CHECK(conv.err.find("conv.yaml:1") != std::string::npos);
}
