// KITTI formats: raw-drive calibration, OXTS GPS/IMU records and their poses, velodyne scans and
// the Eigen-protocol ground-truth depth, odometry calibration, and Eigen split files.
//
// Frames (all metres): velo = Velodyne; cam0 = unrectified left grey camera; rectN = rectified
// camera N (the frame in which image_0N pixels are pinhole-projected by P_rect_0N); imu = OXTS.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

// ---- Raw drive calibration (calib_cam_to_cam.txt, calib_velo_to_cam.txt, calib_imu_to_velo.txt)
struct KittiRawCalibration {
  std::array<Eigen::Matrix<double, 3, 4>, 4> p_rect;  // P_rect_00..03, pixels
  std::array<Eigen::Vector2i, 4> s_rect;              // S_rect_00..03: rectified image size (w, h)
  Eigen::Matrix3d r_rect_00 = Eigen::Matrix3d::Identity();  // rect0_from_cam0 rotation
  Pose3 cam0_from_velo = Pose3::Identity();  // calib_velo_to_cam.txt R, T
  Pose3 velo_from_imu = Pose3::Identity();   // calib_imu_to_velo.txt R, T

  // Intrinsics of rectified camera `cam` (0..3) at its rectified size.
  Intrinsics RectifiedIntrinsics(int cam) const;
  // rectN_from_cam0: R_rect_00 followed by the rectified baseline of P_rect_0N.
  Pose3 RectFromCam0(int cam) const;
  Pose3 RectFromVelo(int cam) const { return RectFromCam0(cam) * cam0_from_velo; }
  Pose3 RectFromImu(int cam) const { return RectFromVelo(cam) * velo_from_imu; }
  // P_rect_0N * R_rect_00 * Tr_velo_to_cam (3x4): the Eigen protocol's velodyne -> pixel map.
  Eigen::Matrix<double, 3, 4> VeloToImage(int cam) const;
};

// Reads the three calibration files from `calib_dir`. Errors name the file, line and key.
Result<KittiRawCalibration> ReadKittiRawCalibration(const std::string& calib_dir);

// ---- OXTS
struct OxtsRecord {
  std::array<double, 30> fields{};  // in dataformat.txt order
  double lat() const { return fields[0]; }    // degrees
  double lon() const { return fields[1]; }    // degrees
  double alt() const { return fields[2]; }    // metres
  double roll() const { return fields[3]; }   // radians
  double pitch() const { return fields[4]; }  // radians
  double yaw() const { return fields[5]; }    // radians
  double vf() const { return fields[8]; }     // forward speed, m/s
};
Result<OxtsRecord> ReadOxtsRecord(const std::string& path);

// The KITTI devkit's convertOxtsToPose: Mercator translation with the scale of the first latitude,
// R = Rz(yaw) Ry(pitch) Rx(roll); returned as imu0_from_imu_i (relative to the first record).
std::vector<Pose3> OxtsToImu0FromImu(const std::vector<OxtsRecord>& records);

// Camera poses world_from_rectN_i with world = rectN at the first record:
// world_from_cam_i = cam_from_imu * imu0_from_imu_i * imu_from_cam.
std::vector<Pose3> OxtsToWorldFromCam(const std::vector<OxtsRecord>& records,
                                      const KittiRawCalibration& calib, int cam);

// ---- Velodyne and Eigen ground-truth depth
// One scan: float32 x, y, z, reflectance per point (metres, velo frame).
Result<std::vector<Eigen::Vector4f>> ReadVelodyneScan(const std::string& path);

enum class GtDepthConvention {
  kLidarForward,  // depth = velodyne x (forward): the published Eigen GT (Monodepth2's export)
  kCameraZ,       // depth = z in the rectified camera frame (about 0.27 m less on KITTI)
};
const char* GtDepthConventionName(GtDepthConvention c);
Result<GtDepthConvention> ParseGtDepthConvention(const std::string& name);

struct VelodyneDepthOptions {
  GtDepthConvention convention = GtDepthConvention::kLidarForward;
  // Published GT places a point at pixel (round(u) - 1, round(v) - 1) (a 1-based legacy of the
  // MATLAB devkit, kept by Monodepth2); false uses round(u), round(v). Rounding is half-to-even,
  // like numpy.
  bool published_pixel_offset = true;
};

// Sparse depth map (CV_32F, metres, 0 = no point) of size `image_size` (w, h): points with
// velodyne x >= 0 projected by VeloToImage(cam); where several fall on a pixel the nearest (by the
// stored depth) wins.
cv::Mat VelodyneToDepthMap(const std::vector<Eigen::Vector4f>& scan,
                           const KittiRawCalibration& calib, int cam, cv::Size image_size,
                           const VelodyneDepthOptions& options = {});

// ---- Odometry calibration (calib.txt: P0..P3, Tr = cam0_from_velo)
struct KittiOdometryCalibration {
  std::array<Eigen::Matrix<double, 3, 4>, 4> p;
  Pose3 cam0_from_velo = Pose3::Identity();
  // camN_from_cam0 from the baseline column of P_N.
  Pose3 CamFromCam0(int cam) const;
};
Result<KittiOdometryCalibration> ReadKittiOdometryCalibration(const std::string& path);

// ---- Eigen split files ("folder frame side" per line, side l = camera 2, r = camera 3)
struct SplitEntry {
  std::string folder;  // e.g. 2011_09_26/2011_09_26_drive_0013_sync
  int frame = 0;
  char side = 'l';
  int camera() const { return side == 'r' ? 3 : 2; }
};
Result<std::vector<SplitEntry>> ReadSplitFile(const std::string& path);

// Translation of the pinhole P = K [I | t] (t = K^-1 p4), metres.
Eigen::Vector3d BaselineFromProjection(const Eigen::Matrix<double, 3, 4>& p);

}  // namespace movedepth
