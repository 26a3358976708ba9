// `movedepth groundtruth`: KITTI velodyne depth (Eigen protocol) and OXTS / odometry poses.
#include <algorithm>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>

#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/parallel.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/lidar_registration.h"

namespace movedepth {
namespace {

constexpr double kDeg = 180.0 / M_PI;

// A relative camera motion cam_i_from_cam_j as the check compares it: the direction of travel in
// camera i (lateral atan2(x, z), vertical atan2(-y, z)), the heading change about camera i's y
// axis (degrees) and the step length (metres).
struct Motion {
  double lateral_deg, vertical_deg, heading_change_deg, length_m;
  nlohmann::json Json() const {
    return {{"lateral_deg", lateral_deg}, {"vertical_deg", vertical_deg}, {"heading_change_deg", heading_change_deg},
            {"length_m", length_m}};
  }
};
Motion MotionOf(const Pose3& cam_i_from_cam_j) {
  const Eigen::Vector3d t = cam_i_from_cam_j.translation();
  const Eigen::Matrix3d r = cam_i_from_cam_j.linear();
  return {std::atan2(t.x(), t.z()) * kDeg, std::atan2(-t.y(), t.z()) * kDeg, std::atan2(r(0, 2), r(2, 2)) * kDeg,
          t.norm()};
}
double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Registers consecutive velodyne scans of `raw`, compares them with the OXTS poses (`poses`,
// world = camera at frame 0) and writes the yaw-corrected trajectory (see GroundTruthOptions).
Result<nlohmann::json> LidarHeadingCheck(const KittiRawSource& raw, const std::vector<Pose3>& poses,
                                         const GroundTruthOptions& o) {
  std::vector<int> scans;
  for (int i = 0; i < static_cast<int>(poses.size()); ++i) {
    if (FileExists(raw.VelodynePath(i))) scans.push_back(i);
  }
  if (scans.size() < 4) {
    return InvalidArgument(raw.Describe() + ": --lidar-heading needs at least 4 frames with velodyne scans and OXTS "
                           "poses (found " + std::to_string(scans.size()) + ")");
  }
  size_t pairs = scans.size() - 1;
  if (o.lidar_max_pairs > 0) pairs = std::min<size_t>(pairs, o.lidar_max_pairs);
  if (pairs < 3) return InvalidArgument("--lidar-max-pairs " + std::to_string(pairs) + ": at least 3 pairs are needed");
  // Every scan a pair uses, read once (the inner ones belong to two pairs).
  std::vector<std::vector<Eigen::Vector3f>> points(pairs + 1);
  for (size_t s = 0; s <= pairs; ++s) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector4f> scan, ReadVelodyneScan(raw.VelodynePath(scans[s])));
    points[s].reserve(scan.size());
    for (const Eigen::Vector4f& q : scan) points[s].push_back(q.head<3>());
  }
  const Pose3 cam_from_velo = raw.calibration().RectFromVelo(raw.camera());
  const Pose3 velo_from_cam = cam_from_velo.inverse();
  std::vector<Result<ScanRegistration>> results(pairs, Internal("not registered"));
  std::vector<Pose3> cam_i_from_cam_j_oxts(pairs);
  Progress progress("lidar-heading", static_cast<int>(pairs), "scan pairs");
  std::mutex progress_mutex;
  int done = 0;
  ParallelFor(pairs, o.threads, [&](size_t p) {
    cam_i_from_cam_j_oxts[p] = poses[scans[p]].inverse() * poses[scans[p + 1]];
    // ParallelFor's body must not throw: PCL's and allocation errors become this pair's Status.
    results[p] = GuardExceptions("scan registration", [&]() -> Result<ScanRegistration> {
      return RegisterScans(points[p], points[p + 1], velo_from_cam * cam_i_from_cam_j_oxts[p] * cam_from_velo);
    });
    std::lock_guard<std::mutex> lock(progress_mutex);
    progress.Update(++done);
  });
  progress.Finish();
  nlohmann::json rows = nlohmann::json::array();
  std::vector<double> d_lat, d_ver, d_head, ratio;
  for (size_t p = 0; p < pairs; ++p) {
    const int i = scans[p], j = scans[p + 1];
    if (!results[p].ok()) {
      return results[p].status().WithContext("scans " + std::to_string(i) + " and " + std::to_string(j));
    }
    const ScanRegistration& r = *results[p];
    const Pose3 cam_i_from_cam_j_lidar = cam_from_velo * r.a_from_b * velo_from_cam;
    const bool used = r.converged && r.inlier_fraction >= 0.3;
    const Motion lidar = MotionOf(cam_i_from_cam_j_lidar), oxts = MotionOf(cam_i_from_cam_j_oxts[p]);
    rows.push_back({{"frames", {i, j}}, {"converged", r.converged}, {"inlier_fraction", r.inlier_fraction},
                    {"inlier_rms_m", r.inlier_rms_m}, {"used", used}, {"lidar", lidar.Json()},
                    {"oxts", oxts.Json()}});
    if (!used || oxts.length_m < 0.5) continue;  // no direction of travel at a stop
    d_lat.push_back(lidar.lateral_deg - oxts.lateral_deg);
    d_ver.push_back(lidar.vertical_deg - oxts.vertical_deg);
    d_head.push_back(lidar.heading_change_deg - oxts.heading_change_deg);
    ratio.push_back(lidar.length_m / oxts.length_m);
  }
  if (d_lat.size() < 3) {
    return InvalidArgument(raw.Describe() + ": only " + std::to_string(d_lat.size()) + " of " + std::to_string(pairs) +
                           " scan pairs registered with enough overlap while moving (at least 3 needed)");
  }
  const double yaw = Median(d_lat);
  // Turning every camera by R_y(yaw) (C^-1 = R_y(yaw), pose' = C^-1 pose C) adds `yaw` to the
  // lateral angle of every relative translation and keeps the heading changes.
  const Pose3 yaw_turn(Eigen::AngleAxisd(yaw / kDeg, Eigen::Vector3d::UnitY()));
  std::vector<Pose3> corrected;
  for (const Pose3& pose : poses) corrected.push_back(yaw_turn * pose * yaw_turn.inverse());
  const std::string path = o.out_dir + "/gt_trajectory_kitti_lidar_heading.txt";
  MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(path, corrected));
  return nlohmann::json{
      {"pairs", rows},
      {"pairs_used", d_lat.size()},
      {"median_lidar_minus_oxts", {{"lateral_deg", yaw}, {"vertical_deg", Median(d_ver)},
                                   {"heading_change_deg", Median(d_head)}, {"length_ratio", Median(ratio)}}},
      {"yaw_correction_deg", yaw},
      {"trajectory", path},
      {"method", "consecutive velodyne scans registered by generalized ICP (0.2 m voxels, 3-50 m, correspondences "
                 "2 / 1 / 0.5 m) from the OXTS relative pose; used: converged, >= 30 % of points within 0.3 m, "
                 "OXTS step >= 0.5 m. Angles of the relative translation in the earlier camera: lateral "
                 "atan2(x, z), vertical atan2(-y, z). The trajectory file is the OXTS one with every camera turned "
                 "about its y axis by the median lateral difference; the vertical difference is not corrected"}};
}

}  // namespace

Status RunGroundTruth(const GroundTruthOptions& o) {
  MOVEDEPTH_ASSIGN_OR_RETURN(GtDepthConvention convention, ParseGtDepthConvention(o.convention));
  FrameSourceOptions so;
  so.path = o.input;
  so.calib_path = o.calib;
  so.camera = o.camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> source, OpenFrameSource(so));
  MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(o.out_dir, o.overwrite));

  nlohmann::json report = {{"input", o.input},
                           {"kind", SourceKindName(source->kind())},
                           {"frames", source->NumFrames()}};
  std::vector<Pose3> poses;
  std::vector<TimedPose> timed;
  for (int i = 0; i < source->NumFrames(); ++i) {
    auto p = source->GroundTruthWorldFromCam(i);
    if (!p) break;
    poses.push_back(*p);
  }
  if (!poses.empty()) {
    // Timestamps come from the image list without decoding pixels.
    if (auto* list = dynamic_cast<ImageListSource*>(source.get())) {
      for (size_t i = 0; i < poses.size(); ++i) timed.push_back({list->images()[i].timestamp_s, poses[i]});
    }
    MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(o.out_dir + "/gt_trajectory_kitti.txt", poses));
    MOVEDEPTH_RETURN_IF_ERROR(WriteTumTrajectory(
        o.out_dir + "/gt_trajectory_tum.txt", timed,
        "ground truth world_from_cam of camera " + std::to_string(o.camera) +
            " (world = that camera at frame 0)\nunits: seconds, metres; quaternion qx qy qz qw\n"
            "timestamp tx ty tz qx qy qz qw"));
  }
  report["poses"] = poses.size();

  int depth_maps = 0;
  if (auto* raw = dynamic_cast<KittiRawSource*>(source.get())) {
    const std::string depth_dir = o.out_dir + "/depth";
    std::filesystem::create_directories(depth_dir);
    VelodyneDepthOptions vo;
    vo.convention = convention;
    Progress progress("gt-depth", raw->NumFrames());
    for (int i = 0; i < raw->NumFrames(); ++i) {
      progress.Update(i + 1);
      if (!FileExists(raw->VelodynePath(i))) continue;
      MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat depth, raw->GroundTruthDepth(i, vo));
      char name[32];
      std::snprintf(name, sizeof(name), "/%010d.png", raw->FrameNumber(i));
      MOVEDEPTH_RETURN_IF_ERROR(WriteDepthPng(depth_dir + name, depth));
      ++depth_maps;
    }
    progress.Finish();
    report["depth_convention"] = GtDepthConventionName(convention);
    report["depth_png"] = "uint16, metres * 256, 0 = no point";
    report["pixel_placement"] = "published Eigen GT: (round(u) - 1, round(v) - 1), nearest wins";
  }
  report["depth_maps"] = depth_maps;
  if (o.lidar_heading) {
    auto* raw = dynamic_cast<KittiRawSource*>(source.get());
    if (!raw) return InvalidArgument(o.input + ": --lidar-heading needs a KITTI raw drive (velodyne scans and OXTS)");
    MOVEDEPTH_ASSIGN_OR_RETURN(report["lidar_heading"], LidarHeadingCheck(*raw, poses, o));
    const nlohmann::json& m = report["lidar_heading"]["median_lidar_minus_oxts"];
    std::printf("LiDAR vs OXTS, %d scan pairs: direction of travel %+.3f deg lateral, %+.3f deg vertical; heading "
                "change %+.3f deg; length ratio %.4f. Wrote %s (yaw %+.3f deg)\n",
                report["lidar_heading"]["pairs_used"].get<int>(), m["lateral_deg"].get<double>(),
                m["vertical_deg"].get<double>(), m["heading_change_deg"].get<double>(), m["length_ratio"].get<double>(),
                report["lidar_heading"]["trajectory"].get<std::string>().c_str(), m["lateral_deg"].get<double>());
  }
  return WriteFileAtomically(o.out_dir + "/groundtruth.json", report.dump(2) + "\n");
}

}  // namespace movedepth
