#include "movedepth/core/pose.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace movedepth {

Pose3 PoseFromKitti12(const std::array<double, 12>& v) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[r * 4 + c];
  Pose3 pose;
  pose.matrix() = m;
  return pose;
}

std::array<double, 12> PoseToKitti12(const Pose3& b_from_a) {
  std::array<double, 12> v{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) v[r * 4 + c] = b_from_a.matrix()(r, c);
  return v;
}

Pose3 PoseFromTranslationQuaternion(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) {
  Pose3 pose = Pose3::Identity();
  pose.linear() = q.normalized().toRotationMatrix();
  pose.translation() = t;
  return pose;
}

Pose3 Orthonormalized(const Eigen::Matrix4d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.topLeftCorner<3, 3>(),
                                        Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  Pose3 pose = Pose3::Identity();
  pose.linear() = r;
  pose.translation() = m.topRightCorner<3, 1>();
  return pose;
}

double RotationAngleRad(const Pose3& pose) {
  // atan2(sin, cos) rather than acos(cos): acos loses all precision near 0 (a trace off by 1e-6,
  // e.g. from calibration matrices printed with 6 digits, would read as 1e-3 rad).
  const Eigen::Matrix3d& r = pose.linear();
  const double s = 0.5 * Eigen::Vector3d(r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1)).norm();
  const double c = 0.5 * (r.trace() - 1.0);
  return std::atan2(s, c);
}

}  // namespace movedepth
