// SPDX-License-Identifier: Apache-2.0
// Loading, validating and saving the stereo calibration file.
#include "pipeline/stereo_calibration.hpp"

#include <cmath>
#include <filesystem>
#include <opencv2/core/persistence.hpp>

#include "pipeline/storage_file.hpp"

namespace labelpose {
namespace {

cv::Matx33d skew(const cv::Vec3d& t) { return {0, -t[2], t[1], t[2], 0, -t[0], -t[1], t[0], 0}; }

bool all_finite(const cv::Mat& m) { return cv::checkRange(m, true, nullptr, -1e12, 1e12); }

Status check_camera_matrix(const cv::Matx33d& M, const char* key) {
  if (!all_finite(cv::Mat(M))) return Status::Fail(std::string(key) + ": non-finite value");
  if (!(M(0, 0) > 0) || !(M(1, 1) > 0)) {
    return Status::Fail(std::string(key) + ": focal lengths must be positive (fx=" +
                        std::to_string(M(0, 0)) + ", fy=" + std::to_string(M(1, 1)) + ")");
  }
  if (M(1, 0) != 0 || M(2, 0) != 0 || M(2, 1) != 0 || M(2, 2) != 1) {
    return Status::Fail(std::string(key) +
                        ": not a camera matrix (expected [fx s cx; 0 fy cy; 0 0 1])");
  }
  if (M(0, 2) <= 0 || M(1, 2) <= 0) {
    return Status::Fail(std::string(key) + ": principal point must be positive");
  }
  return Status::Ok();
}

Status check_distortion(const cv::Mat& D, const char* key) {
  const int n = static_cast<int>(D.total());
  if (D.empty() || (D.rows != 1 && D.cols != 1) ||
      (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)) {
    return Status::Fail(std::string(key) +
                        ": expected a 1xN distortion vector with N in {4,5,8,12,14}, got " +
                        std::to_string(D.rows) + "x" + std::to_string(D.cols));
  }
  if (!all_finite(D)) return Status::Fail(std::string(key) + ": non-finite value");
  return Status::Ok();
}

}  // namespace

cv::Matx33d StereoCalibration::essential() const { return skew(T) * R; }

cv::Matx33d StereoCalibration::fundamental() const { return M2.inv().t() * essential() * M1.inv(); }

Status validate(const StereoCalibration& c) {
  if (auto s = check_camera_matrix(c.M1, "M1"); !s) return s;
  if (auto s = check_distortion(c.D1, "D1"); !s) return s;
  if (auto s = check_camera_matrix(c.M2, "M2"); !s) return s;
  if (auto s = check_distortion(c.D2, "D2"); !s) return s;
  if (!all_finite(cv::Mat(c.R))) return Status::Fail("R: non-finite value");
  const double orth = cv::norm(c.R * c.R.t() - cv::Matx33d::eye(), cv::NORM_INF);
  if (orth > 1e-4 || std::abs(cv::determinant(c.R) - 1.0) > 1e-4) {
    return Status::Fail("R: not a proper rotation (|R R^T - I| = " + std::to_string(orth) +
                        ", det = " + std::to_string(cv::determinant(c.R)) + ")");
  }
  if (!all_finite(cv::Mat(c.T))) return Status::Fail("T: non-finite value");
  if (cv::norm(c.T) < 1e-6) return Status::Fail("T: baseline is zero");
  if (c.image_width < 0 || c.image_height < 0 || (c.image_width == 0) != (c.image_height == 0)) {
    return Status::Fail("image_width/image_height: must both be positive or both absent");
  }
  return Status::Ok();
}

Status check_image_size(const StereoCalibration& c, int width, int height) {
  if (c.image_width == 0) return Status::Ok();
  if (width != c.image_width || height != c.image_height) {
    return Status::Fail("image size " + std::to_string(width) + "x" + std::to_string(height) +
                        " does not match the calibration's image_width x image_height " +
                        std::to_string(c.image_width) + "x" + std::to_string(c.image_height));
  }
  return Status::Ok();
}

namespace {

/// Reads and validates the calibration in `file`.
Result<StereoCalibration> read_calibration(const StorageFile& file) {
  StereoCalibration c;
  cv::Mat m1, m2, r, t;
  for (auto [key, rows, cols, out] : {std::tuple<const char*, int, int, cv::Mat*>{"M1", 3, 3, &m1},
                                      {"D1", 0, 0, &c.D1},
                                      {"M2", 3, 3, &m2},
                                      {"D2", 0, 0, &c.D2},
                                      {"R", 3, 3, &r},
                                      {"T", 3, 1, &t}}) {
    cv::Mat m;
    if (auto st = file.matrix(key, 16, m); !st) return Error{st.error()};
    if (rows > 0 && m.rows * m.cols != rows * cols) {
      return Error{file.name() + ": " + key + ": expected " + std::to_string(rows) + "x" +
                   std::to_string(cols) + ", got " + std::to_string(m.rows) + "x" +
                   std::to_string(m.cols)};
    }
    *out = rows > 0 ? m.reshape(1, rows) : m.reshape(1, 1);
  }
  c.M1 = cv::Matx33d(m1);
  c.M2 = cv::Matx33d(m2);
  c.R = cv::Matx33d(r);
  c.T = cv::Vec3d(t.at<double>(0), t.at<double>(1), t.at<double>(2));
  for (auto [key, out] : {std::pair<const char*, int*>{"image_width", &c.image_width},
                          {"image_height", &c.image_height}}) {
    if (auto st = file.optional_int(key, *out); !st) return Error{st.error()};
  }
  if (auto s = validate(c); !s) return Error{file.name() + ": " + s.error()};
  return c;
}

}  // namespace

Result<StereoCalibration> load_stereo_calibration(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) {
    return Error{path + ": calibration file not found or not a regular file"};
  }
  const auto file = StorageFile::load(path);
  if (!file) return Error{file.error()};
  return read_calibration(*file);
}

Result<StereoCalibration> parse_stereo_calibration(const std::string& text,
                                                   const std::string& name) {
  const auto file = StorageFile::parse(text, name);
  if (!file) return Error{file.error()};
  return read_calibration(*file);
}

Status save_stereo_calibration(const StereoCalibration& c, const std::string& path) {
  if (auto st = check_storage_path(path); !st) return st;
  try {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    if (!fs.isOpened()) return Status::Fail(path + ": cannot open for writing");
    fs << "M1" << cv::Mat(c.M1) << "D1" << c.D1 << "M2" << cv::Mat(c.M2) << "D2" << c.D2;
    fs << "R" << cv::Mat(c.R) << "T" << cv::Mat(c.T);
    if (c.image_width > 0) fs << "image_width" << c.image_width << "image_height" << c.image_height;
  } catch (const cv::Exception& e) {
    return Status::Fail(path + ": cannot write calibration: " + e.msg);
  }
  return Status::Ok();
}

}  // namespace labelpose
