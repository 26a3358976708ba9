#include "movedepth/core/trajectory_io.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "movedepth/core/file_util.h"
#include "text_util.h"

namespace movedepth {
namespace {

// A rotation block read from text must be a rotation up to print rounding.
Status CheckRotation(const Eigen::Matrix3d& r, const std::string& where) {
  const double err = (r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(err < 1e-3) || !(r.determinant() > 0)) {
    return ParseError(where + ": rotation block is not a rotation (|R R^T - I| = " +
                      std::to_string(err) + ")");
  }
  return Status::Ok();
}

std::string FormatDouble(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.12e", v);
  return buf;
}

}  // namespace

Result<std::vector<Pose3>> ReadKittiTrajectory(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> lines, internal::ReadLines(path));
  std::vector<Pose3> poses;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (internal::Trim(lines[i]).empty()) continue;
    const std::string where = path + ":" + std::to_string(i + 1);
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> v, internal::ParseNumbers(lines[i], where));
    if (v.size() != 12) {
      return ParseError(where + ": " + std::to_string(v.size()) +
                        " numbers, expected 12 (a 3x4 pose, row-major)");
    }
    std::array<double, 12> a;
    std::copy(v.begin(), v.end(), a.begin());
    Pose3 pose = PoseFromKitti12(a);
    MOVEDEPTH_RETURN_IF_ERROR(CheckRotation(pose.linear(), where));
    poses.push_back(Orthonormalized(pose.matrix()));
  }
  if (poses.empty()) return ParseError(path + ": no poses");
  return poses;
}

Status WriteKittiTrajectory(const std::string& path, const std::vector<Pose3>& world_from_cam) {
  std::string out;
  for (const Pose3& pose : world_from_cam) {
    const std::array<double, 12> v = PoseToKitti12(pose);
    for (int i = 0; i < 12; ++i) out += (i ? " " : "") + FormatDouble(v[i]);
    out += "\n";
  }
  return WriteFileAtomically(path, out);
}

Result<std::vector<TimedPose>> ReadTumTrajectory(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> lines, internal::ReadLines(path));
  std::vector<TimedPose> poses;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string line = internal::Trim(lines[i]);
    if (line.empty() || line[0] == '#') continue;
    const std::string where = path + ":" + std::to_string(i + 1);
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> v, internal::ParseNumbers(line, where));
    if (v.size() != 8) {
      return ParseError(where + ": " + std::to_string(v.size()) +
                        " numbers, expected 8 (timestamp tx ty tz qx qy qz qw)");
    }
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);  // Eigen's constructor takes w first
    if (std::abs(q.norm() - 1.0) > 1e-3) {
      return ParseError(where + ": quaternion norm " + std::to_string(q.norm()) + " is not 1");
    }
    if (!poses.empty() && !(v[0] > poses.back().timestamp_s)) {
      return ParseError(where + ": timestamps must increase");
    }
    poses.push_back({v[0], PoseFromTranslationQuaternion({v[1], v[2], v[3]}, q)});
  }
  if (poses.empty()) return ParseError(path + ": no poses");
  return poses;
}

Status WriteTumTrajectory(const std::string& path, const std::vector<TimedPose>& poses,
                          const std::string& header) {
  std::string out;
  std::istringstream h(header);
  for (std::string line; std::getline(h, line);) out += "# " + line + "\n";
  for (const TimedPose& p : poses) {
    const Eigen::Quaterniond q(p.world_from_cam.linear());
    const Eigen::Vector3d t = p.world_from_cam.translation();
    char buf[256];
    std::snprintf(buf, sizeof(buf), "%.9f %.12e %.12e %.12e %.12e %.12e %.12e %.12e\n",
                  p.timestamp_s, t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    out += buf;
  }
  return WriteFileAtomically(path, out);
}

}  // namespace movedepth
