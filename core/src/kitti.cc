#include "movedepth/core/kitti.h"

#include <cmath>
#include <fstream>
#include <limits>

#include "text_util.h"

namespace movedepth {
namespace {

using internal::KeyValueFile;

Eigen::Matrix<double, 3, 4> ToMatrix34(const std::vector<double>& v) {
  Eigen::Matrix<double, 3, 4> m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[r * 4 + c];
  return m;
}

Eigen::Matrix3d ToMatrix33(const std::vector<double>& v) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = v[r * 3 + c];
  return m;
}

// A calibration "R: 9 numbers / T: 3 numbers" file as a rigid transform.
Result<Pose3> ReadRigidCalib(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(KeyValueFile file, internal::ReadKeyValueFile(path));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> r, file.Numbers("R", 9));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> t, file.Numbers("T", 3));
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = ToMatrix33(r);
  m.topRightCorner<3, 1>() = Eigen::Vector3d(t[0], t[1], t[2]);
  return Orthonormalized(m);
}

Eigen::Matrix3d RotX(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).matrix(); }
Eigen::Matrix3d RotY(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).matrix(); }
Eigen::Matrix3d RotZ(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).matrix(); }

}  // namespace

Eigen::Vector3d BaselineFromProjection(const Eigen::Matrix<double, 3, 4>& p) {
  return p.leftCols<3>().inverse() * p.col(3);
}

Intrinsics KittiRawCalibration::RectifiedIntrinsics(int cam) const {
  return Intrinsics::FromK(p_rect[cam].leftCols<3>(), s_rect[cam].x(), s_rect[cam].y());
}

Pose3 KittiRawCalibration::RectFromCam0(int cam) const {
  Pose3 rect0_from_cam0 = Pose3::Identity();
  rect0_from_cam0.linear() = r_rect_00;
  Pose3 rect_from_rect0 = Pose3::Identity();
  rect_from_rect0.translation() = BaselineFromProjection(p_rect[cam]);
  return rect_from_rect0 * rect0_from_cam0;
}

Eigen::Matrix<double, 3, 4> KittiRawCalibration::VeloToImage(int cam) const {
  Eigen::Matrix4d r_rect = Eigen::Matrix4d::Identity();
  r_rect.topLeftCorner<3, 3>() = r_rect_00;
  return p_rect[cam] * r_rect * cam0_from_velo.matrix();
}

Result<KittiRawCalibration> ReadKittiRawCalibration(const std::string& dir) {
  KittiRawCalibration calib;
  const std::string cam_path = dir + "/calib_cam_to_cam.txt";
  MOVEDEPTH_ASSIGN_OR_RETURN(KeyValueFile cam, internal::ReadKeyValueFile(cam_path));
  for (int i = 0; i < 4; ++i) {
    const std::string n = "0" + std::to_string(i);
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> p, cam.Numbers("P_rect_" + n, 12));
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> s, cam.Numbers("S_rect_" + n, 2));
    calib.p_rect[i] = ToMatrix34(p);
    if (!(p[0] > 0 && p[5] > 0 && p[10] == 1.0)) {
      return ParseError(cam_path + ": key 'P_rect_" + n + "' is not a pinhole projection");
    }
    if (!(s[0] >= 1 && s[1] >= 1 && s[0] <= 100000 && s[1] <= 100000) || s[0] != std::floor(s[0]) ||
        s[1] != std::floor(s[1])) {
      return ParseError(cam_path + ": key 'S_rect_" + n + "' is not a positive integer size (at most 100000)");
    }
    calib.s_rect[i] = Eigen::Vector2i(static_cast<int>(s[0]), static_cast<int>(s[1]));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> r_rect, cam.Numbers("R_rect_00", 9));
  calib.r_rect_00 = ToMatrix33(r_rect);
  MOVEDEPTH_ASSIGN_OR_RETURN(calib.cam0_from_velo, ReadRigidCalib(dir + "/calib_velo_to_cam.txt"));
  MOVEDEPTH_ASSIGN_OR_RETURN(calib.velo_from_imu, ReadRigidCalib(dir + "/calib_imu_to_velo.txt"));
  return calib;
}

Result<OxtsRecord> ReadOxtsRecord(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> lines, internal::ReadLines(path));
  if (lines.empty() || internal::Trim(lines[0]).empty()) return ParseError(path + ": file is empty");
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> v, internal::ParseNumbers(lines[0], path + ":1"));
  if (v.size() != 30) {
    return ParseError(path + ":1: " + std::to_string(v.size()) + " numbers, expected 30 OXTS fields");
  }
  OxtsRecord rec;
  std::copy(v.begin(), v.end(), rec.fields.begin());
  return rec;
}

std::vector<Pose3> OxtsToImu0FromImu(const std::vector<OxtsRecord>& records) {
  std::vector<Pose3> poses;
  if (records.empty()) return poses;
  constexpr double kEarthRadiusM = 6378137.0;
  const double scale = std::cos(records[0].lat() * M_PI / 180.0);
  Pose3 imu0_from_world = Pose3::Identity();
  for (size_t i = 0; i < records.size(); ++i) {
    const OxtsRecord& r = records[i];
    Pose3 world_from_imu = Pose3::Identity();
    world_from_imu.translation() =
        Eigen::Vector3d(scale * r.lon() * M_PI * kEarthRadiusM / 180.0,
                        scale * kEarthRadiusM * std::log(std::tan((90.0 + r.lat()) * M_PI / 360.0)),
                        r.alt());
    world_from_imu.linear() = RotZ(r.yaw()) * RotY(r.pitch()) * RotX(r.roll());
    if (i == 0) imu0_from_world = world_from_imu.inverse();
    poses.push_back(imu0_from_world * world_from_imu);
  }
  return poses;
}

std::vector<Pose3> OxtsToWorldFromCam(const std::vector<OxtsRecord>& records,
                                      const KittiRawCalibration& calib, int cam) {
  const Pose3 cam_from_imu = calib.RectFromImu(cam);
  const Pose3 imu_from_cam = cam_from_imu.inverse();
  std::vector<Pose3> poses;
  for (const Pose3& imu0_from_imu : OxtsToImu0FromImu(records)) {
    poses.push_back(cam_from_imu * imu0_from_imu * imu_from_cam);
  }
  return poses;
}

Result<std::vector<Eigen::Vector4f>> ReadVelodyneScan(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return NotFound(path + ": cannot open velodyne scan");
  const std::streamsize bytes = in.tellg();
  if (bytes % 16 != 0) {
    return ParseError(path + ": size " + std::to_string(bytes) +
                      " bytes is not a multiple of 16 (float32 x, y, z, reflectance)");
  }
  std::vector<Eigen::Vector4f> points(static_cast<size_t>(bytes / 16));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(points.data()), bytes)) return IoError(path + ": read error");
  return points;
}

const char* GtDepthConventionName(GtDepthConvention c) {
  return c == GtDepthConvention::kLidarForward ? "lidar_forward" : "camera_z";
}

Result<GtDepthConvention> ParseGtDepthConvention(const std::string& name) {
  if (name == "lidar_forward") return GtDepthConvention::kLidarForward;
  if (name == "camera_z") return GtDepthConvention::kCameraZ;
  return InvalidArgument("unknown depth convention '" + name + "' (lidar_forward | camera_z)");
}

cv::Mat VelodyneToDepthMap(const std::vector<Eigen::Vector4f>& scan,
                           const KittiRawCalibration& calib, int cam, cv::Size size,
                           const VelodyneDepthOptions& options) {
  const Eigen::Matrix<double, 3, 4> p = calib.VeloToImage(cam);
  const Pose3 rect_from_velo = calib.RectFromVelo(cam);
  cv::Mat depth(size, CV_32F, cv::Scalar(0));
  const int offset = options.published_pixel_offset ? 1 : 0;
  for (const Eigen::Vector4f& pt : scan) {
    if (pt.x() < 0) continue;
    const Eigen::Vector4d x(pt.x(), pt.y(), pt.z(), 1.0);
    const Eigen::Vector3d uvw = p * x;
    if (!(uvw.z() > 0)) continue;
    // std::nearbyint rounds half to even under the default rounding mode, like numpy.round.
    const double u = std::nearbyint(uvw.x() / uvw.z()) - offset;
    const double v = std::nearbyint(uvw.y() / uvw.z()) - offset;
    if (u < 0 || v < 0 || u >= size.width || v >= size.height) continue;
    const double d = options.convention == GtDepthConvention::kLidarForward
                         ? pt.x()
                         : (rect_from_velo * x.head<3>()).z();
    if (!(d > 0)) continue;
    float& cell = depth.at<float>(static_cast<int>(v), static_cast<int>(u));
    if (cell == 0.0f || d < cell) cell = static_cast<float>(d);
  }
  return depth;
}

Pose3 KittiOdometryCalibration::CamFromCam0(int cam) const {
  Pose3 pose = Pose3::Identity();
  pose.translation() = BaselineFromProjection(p[cam]);
  return pose;
}

Result<KittiOdometryCalibration> ReadKittiOdometryCalibration(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(KeyValueFile file, internal::ReadKeyValueFile(path));
  KittiOdometryCalibration calib;
  for (int i = 0; i < 4; ++i) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> p, file.Numbers("P" + std::to_string(i), 12));
    calib.p[i] = ToMatrix34(p);
    if (!(p[0] > 0 && p[5] > 0 && p[10] == 1.0)) {
      return ParseError(path + ": key 'P" + std::to_string(i) + "' is not a pinhole projection");
    }
  }
  if (file.Has("Tr")) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> tr, file.Numbers("Tr", 12));
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topRows<3>() = ToMatrix34(tr);
    calib.cam0_from_velo = Orthonormalized(m);
  }
  return calib;
}

Result<std::vector<SplitEntry>> ReadSplitFile(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> lines, internal::ReadLines(path));
  std::vector<SplitEntry> entries;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string line = internal::Trim(lines[i]);
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(i + 1);
    char folder[1024];
    long long frame;
    char side[8];
    char extra[2];
    const int n = std::sscanf(line.c_str(), "%1023s %lld %7s %1s", folder, &frame, side, extra);
    if (n != 3 || (side[0] != 'l' && side[0] != 'r') || side[1] != '\0' || frame < 0 ||
        frame > std::numeric_limits<int>::max()) {
      return ParseError(where + ": expected 'folder frame side' (side l or r), got '" + line + "'");
    }
    entries.push_back({folder, static_cast<int>(frame), side[0]});
  }
  if (entries.empty()) return ParseError(path + ": split file has no entries");
  return entries;
}

}  // namespace movedepth
