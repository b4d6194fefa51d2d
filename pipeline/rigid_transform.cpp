// SPDX-License-Identifier: Apache-2.0
// Rigid transforms and the robot_from_cam file.
#include "pipeline/rigid_transform.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <opencv2/core/persistence.hpp>

#include "pipeline/storage_file.hpp"

namespace labelpose {

RigidTransform RigidTransform::inverse() const {
  RigidTransform inv;
  inv.R = R.t();
  inv.t_mm = -(inv.R * t_mm);
  return inv;
}

cv::Matx44d RigidTransform::matrix() const {
  cv::Matx44d m = cv::Matx44d::eye();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = R(r, c);
    m(r, 3) = t_mm[r];
  }
  return m;
}

RigidTransform compose(const RigidTransform& c_from_b, const RigidTransform& b_from_a) {
  RigidTransform c_from_a;
  c_from_a.R = c_from_b.R * b_from_a.R;
  c_from_a.t_mm = c_from_b.R * b_from_a.t_mm + c_from_b.t_mm;
  return c_from_a;
}

Result<RigidTransform> rigid_transform_from_matrix(const cv::Matx44d& m, double tolerance) {
  if (!cv::checkRange(cv::Mat(m), true, nullptr, -1e12, 1e12)) {
    return Error{"non-finite value in the 4x4 matrix"};
  }
  if (std::abs(m(3, 0)) > 1e-9 || std::abs(m(3, 1)) > 1e-9 || std::abs(m(3, 2)) > 1e-9 ||
      std::abs(m(3, 3) - 1) > 1e-9) {
    return Error{"last row of the 4x4 matrix must be 0 0 0 1"};
  }
  RigidTransform t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.R(r, c) = m(r, c);
    t.t_mm[r] = m(r, 3);
  }
  const double orth = cv::norm(t.R * t.R.t() - cv::Matx33d::eye(), cv::NORM_INF);
  const double det = cv::determinant(t.R);
  if (orth > tolerance || std::abs(det - 1) > tolerance) {
    return Error{"the 3x3 block is not a proper rotation (|R R^T - I| = " + std::to_string(orth) +
                 ", det = " + std::to_string(det) + ")"};
  }
  cv::SVD svd(cv::Mat(t.R), cv::SVD::FULL_UV);
  t.R = cv::Matx33d(cv::Mat(svd.u * svd.vt));
  return t;
}

double rotation_difference_deg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d d = a.t() * b;
  const double c = std::clamp((cv::trace(d) - 1.0) / 2.0, -1.0, 1.0);
  // acos loses precision near 0; the skew part gives sin directly.
  const double s = 0.5 * std::sqrt(std::pow(d(2, 1) - d(1, 2), 2) + std::pow(d(0, 2) - d(2, 0), 2) +
                                   std::pow(d(1, 0) - d(0, 1), 2));
  return std::atan2(s, c) * 180.0 / std::numbers::pi;
}

Status save_robot_from_cam(const RigidTransform& robot_from_cam, const HandEyeReport& report,
                           const std::string& path) {
  if (auto st = check_storage_path(path); !st) return st;
  try {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    if (!fs.isOpened()) return Status::Fail(path + ": cannot open for writing");
    fs.writeComment("x_in_robot = R * x_in_cam + t, camera = left camera of the stereo rig, mm");
    fs << "robot_from_cam" << cv::Mat(robot_from_cam.matrix());
    fs << "units"
       << "mm";
    fs << "poses_used" << report.poses_used;
    fs << "residual_translation_rms_mm" << report.residual_translation_rms_mm;
    fs << "residual_translation_max_mm" << report.residual_translation_max_mm;
    fs << "residual_rotation_rms_deg" << report.residual_rotation_rms_deg;
    fs << "residual_rotation_max_deg" << report.residual_rotation_max_deg;
    fs << "method" << report.method;
    fs << "calibration_file" << report.calibration_file;
  } catch (const cv::Exception& e) {
    return Status::Fail(path + ": cannot write robot_from_cam: " + e.msg);
  }
  return Status::Ok();
}

namespace {

/// Reads and checks the transform in `file`.
Result<RigidTransform> read_robot_from_cam(const StorageFile& file) {
  cv::Mat m;
  if (auto st = file.matrix("robot_from_cam", 4, m); !st) return Error{st.error()};
  std::string units = "mm";
  if (auto st = file.optional_string("units", units); !st) return Error{st.error()};
  if (units != "mm") return Error{file.name() + ": units: only 'mm' is supported"};
  if (m.total() != 16) {
    return Error{file.name() + ": robot_from_cam: expected 4x4, got " + std::to_string(m.rows) +
                 "x" + std::to_string(m.cols)};
  }
  auto t = rigid_transform_from_matrix(cv::Matx44d(m.reshape(1, 4)));
  if (!t) return Error{file.name() + ": robot_from_cam: " + t.error()};
  return t;
}

}  // namespace

Result<RigidTransform> load_robot_from_cam(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) {
    return Error{path + ": robot_from_cam file not found or not a regular file"};
  }
  const auto file = StorageFile::load(path);
  if (!file) return Error{file.error()};
  return read_robot_from_cam(*file);
}

Result<RigidTransform> parse_robot_from_cam(const std::string& text, const std::string& name) {
  const auto file = StorageFile::parse(text, name);
  if (!file) return Error{file.error()};
  return read_robot_from_cam(*file);
}

}  // namespace labelpose
