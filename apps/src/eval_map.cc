// `movedepth eval-map`: a reconstruct output folder's map against the drive's LiDAR scans.
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>

#include "format_util.h"
#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_layout.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/parallel.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/synth_layout.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/map_metrics.h"

namespace movedepth {
namespace {

// A synthetic drive (exact dense depth) is scored against that depth instead of LiDAR scans.
bool DenseReference(const KittiRawSource& src) {
  return IsDirectory(src.path() + "/" + synth_layout::kDenseDepthDir);
}
constexpr int kDenseFrameStride = 5, kDensePixelStride = 4;

// Frame `idx`'s exact depth, every kDensePixelStride-th pixel without the independently moving
// cars (they are elsewhere in the other frames), as points in its camera frame (metres).
Result<std::vector<Eigen::Vector3d>> DenseFramePoints(const KittiRawSource& src, int idx, double max_depth_m) {
  const Intrinsics k = src.intrinsics();
  const int number = src.FrameNumber(idx);
  const std::string path = synth_layout::DenseDepthPath(src.path(), number);
  MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat depth, ReadDepthPng(path));
  if (depth.cols != k.width || depth.rows != k.height) return InvalidArgument(path + ": not the size of the drive's images");
  MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat moving, synth_layout::ReadMovingMask(src.path(), number));
  std::vector<Eigen::Vector3d> pts;
  for (int y = 0; y < depth.rows; y += kDensePixelStride) {
    for (int x = 0; x < depth.cols; x += kDensePixelStride) {
      const float z = depth.at<float>(y, x);
      if (!(z > 0.5f) || z > max_depth_m || (!moving.empty() && moving.at<uint8_t>(y, x))) continue;
      pts.push_back(k.Unproject(x, y, z));
    }
  }
  return pts;
}

// Frame `idx`'s velodyne scan where the camera saw it (in front, inside the image, up to
// max_depth_m), in its camera frame (metres).
Result<std::vector<Eigen::Vector3d>> ScanPoints(const KittiRawSource& src, int idx, double max_depth_m) {
  const Intrinsics k = src.intrinsics();
  const Pose3 cam_from_velo = src.calibration().RectFromVelo(src.camera());
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector4f> scan, ReadVelodyneScan(src.VelodynePath(idx)));
  std::vector<Eigen::Vector3d> pts;
  for (const Eigen::Vector4f& p : scan) {
    const Eigen::Vector3d x = cam_from_velo * p.head<3>().cast<double>();
    if (!(x.z() > 0.5) || x.z() > max_depth_m) continue;
    const Eigen::Vector2d uv = k.Project(x);
    if (uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > k.width - 0.5 || uv.y() > k.height - 0.5) continue;
    pts.push_back(x);
  }
  return pts;
}

// The reference in the world of the reconstruction (the first kept camera), thinned to one point
// per voxel_m cube: the LiDAR scans of the reconstructed frames, or with `dense` (a synthetic
// drive) every kDenseFrameStride-th frame's exact depth. `cam_from_world` gets the camera pose of
// every frame used.
// The ground-truth world_from_cam of a frame of the drive (its own, or --gt-poses').
using GtPoses = std::function<std::optional<Pose3>(int)>;

Result<std::vector<Eigen::Vector3f>> ReferencePoints(const KittiRawSource& src, const GtPoses& gt_pose,
                                                     const std::vector<int>& indices, bool dense,
                                                     const EvalMapOptions& o, int* scans,
                                                     std::vector<Pose3>* cam_from_world) {
  const std::optional<Pose3> first = gt_pose(indices.front());
  if (!first) return NotFound(src.Describe() + ": no ground-truth poses (OXTS) to place the scans");
  const Pose3 world0_from_gtworld = first->inverse();
  std::vector<MapPoint> seen;
  *scans = 0;
  for (size_t j = 0; j < indices.size(); j += dense ? kDenseFrameStride : 1) {
    const int idx = indices[j];
    if (!dense && !FileExists(src.VelodynePath(idx))) continue;
    const std::optional<Pose3> pose = gt_pose(idx);
    if (!pose) continue;
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3d> pts,
                               dense ? DenseFramePoints(src, idx, o.max_depth_m) : ScanPoints(src, idx, o.max_depth_m));
    ++*scans;
    const Pose3 world_from_cam = world0_from_gtworld * *pose;
    cam_from_world->push_back(world_from_cam.inverse());
    for (const Eigen::Vector3d& x : pts) {
      MapPoint q;
      q.position = (world_from_cam * x).cast<float>();
      q.confidence = 1;
      seen.push_back(q);
    }
  }
  if (*scans == 0) {
    return NotFound(src.Describe() + ": none of the reconstructed frames has a velodyne scan or dense depth");
  }
  // One point per voxel (the voxel's mean), by the map's own downsampling.
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> thinned, DownsampleMap(seen, o.voxel_m));
  std::vector<Eigen::Vector3f> out;
  out.reserve(thinned.size());
  for (const MapPoint& p : thinned) out.push_back(p.position);
  return out;
}

// HDL-64E (KITTI's velodyne): vertical field of view +2.0 .. -24.9 degrees.
constexpr double kLidarUpDeg = 2.0, kLidarDownDeg = -24.9;

// The map points some scan could have measured: seen by that frame's camera (in front, inside the
// image, up to max_depth_m) and inside the LiDAR's vertical field of view from its position. Map
// points above the LiDAR's reach (facades, tree tops) have no reference to be compared with.
// With a dense reference: seen by a reference frame's camera within max_depth_m.
std::vector<Eigen::Vector3f> LidarCovered(const std::vector<Eigen::Vector3f>& pts, const KittiRawSource& src,
                                          bool dense, const std::vector<Pose3>& cam_from_world, double max_depth_m,
                                          int threads) {
  const Intrinsics k = src.intrinsics();
  const Pose3 velo_from_cam = src.calibration().RectFromVelo(src.camera()).inverse();
  const double up = std::tan(kLidarUpDeg * M_PI / 180), down = std::tan(kLidarDownDeg * M_PI / 180);
  auto covered = [&](const Eigen::Vector3f& p) {
    for (const Pose3& c : cam_from_world) {
      const Eigen::Vector3d x = c * p.cast<double>();
      if (!(x.z() > 0.5) || x.z() > max_depth_m) continue;
      const Eigen::Vector2d uv = k.Project(x);
      if (uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > k.width - 0.5 || uv.y() > k.height - 0.5) continue;
      if (dense) return true;
      const Eigen::Vector3d v = velo_from_cam * x;
      const double horizontal = std::hypot(v.x(), v.y());
      if (v.z() > up * horizontal || v.z() < down * horizontal) continue;
      return true;
    }
    return false;
  };
  std::vector<char> keep(pts.size(), 0);
  const size_t block = 65536;
  ParallelFor((pts.size() + block - 1) / block, threads, [&](size_t b) {
    for (size_t i = b * block; i < std::min(pts.size(), (b + 1) * block); ++i) keep[i] = covered(pts[i]);
  });
  std::vector<Eigen::Vector3f> out;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (keep[i]) out.push_back(pts[i]);
  }
  return out;
}

// `input_points`: the set's size before MapAccuracy thinned it to `map_points`.
nlohmann::json AccuracyJson(const MapAccuracy& a, size_t input_points) {
  nlohmann::json j = {{"map_points_in_set", input_points}, {"map_points", a.map_points}, {"reference_points", a.reference_points},
                      {"median_m", a.median_m}, {"mean_m", a.mean_m}};
  for (size_t i = 0; i < a.thresholds_m.size(); ++i) {
    const std::string t = Fmt("%.2f", a.thresholds_m[i]);
    j["precision_within_" + t + "_m"] = a.precision[i];
    j["completeness_within_" + t + "_m"] = a.completeness[i];
  }
  return j;
}

}  // namespace

Status RunEvalMap(const EvalMapOptions& o, std::ostream& out) {
  if (o.dir.empty() || o.input.empty()) return InvalidArgument("eval-map needs a reconstruct output folder and --input");
  if (!(o.voxel_m > 0) || !(o.max_depth_m > 0)) return InvalidArgument("--voxel and --max-depth must be > 0");
  const ReconstructLayout layout(o.dir);
  MOVEDEPTH_ASSIGN_OR_RETURN(SummaryInput summary, ReadSummaryInput(layout));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<KittiRawSource> src, KittiRawSource::Open(o.input, summary.camera));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Pose3> est, ReadKittiTrajectory(layout.TrajectoryKitti()));
  if (est.size() != summary.source_indices.size()) {
    return ParseError(layout.TrajectoryKitti() + ": " + std::to_string(est.size()) + " poses but summary.json lists " +
                      std::to_string(summary.source_indices.size()) + " frames");
  }
  for (int idx : summary.source_indices) {
    if (idx < 0 || idx >= src->NumFrames()) {
      return InvalidArgument(o.input + " has no frame " + std::to_string(idx) + " (is it the drive " + o.dir + " was made from?)");
    }
  }
  const bool dense = DenseReference(*src);
  GtPoses gt_pose = [&](int idx) { return src->GroundTruthWorldFromCam(idx); };
  std::vector<Pose3> given;
  if (!o.gt_poses.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(given, ReadKittiTrajectory(o.gt_poses));
    if (static_cast<int>(given.size()) != src->NumFrames()) {
      return InvalidArgument(o.gt_poses + ": " + std::to_string(given.size()) + " poses but " + o.input + " has " +
                             std::to_string(src->NumFrames()) + " frames (one pose per frame needed)");
    }
    gt_pose = [&](int idx) { return std::optional<Pose3>(given[idx]); };
  }
  int scans = 0;
  std::vector<Pose3> scan_cams;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3f> ref,
                             ReferencePoints(*src, gt_pose, summary.source_indices, dense, o, &scans, &scan_cams));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> map, ReadPly(layout.MapPly()));
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(map.size());
  for (const MapPoint& p : map) pts.push_back(p.position);
  // The trajectory's SE(3) alignment to the ground truth, applied to the map as well.
  std::vector<Pose3> gt;
  const Pose3 g0 = gt_pose(summary.source_indices.front())->inverse();
  for (int idx : summary.source_indices) {
    const std::optional<Pose3> p = gt_pose(idx);
    if (!p) return NotFound(src->Describe() + ": frame " + std::to_string(idx) + " has no ground-truth pose");
    gt.push_back(g0 * *p);
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(AteStats se3, ComputeAte(est, gt, AlignmentKind::kSE3));
  std::vector<Eigen::Vector3f> aligned;
  aligned.reserve(pts.size());
  for (const Eigen::Vector3f& p : pts) aligned.push_back((se3.gt_from_est * p.cast<double>()).cast<float>());
  MapAccuracyOptions mo;
  MOVEDEPTH_ASSIGN_OR_RETURN(MapAccuracy none, ComputeMapAccuracy(pts, ref, mo));
  MOVEDEPTH_ASSIGN_OR_RETURN(MapAccuracy al, ComputeMapAccuracy(aligned, ref, mo));
  // The same over the map points the LiDAR could have measured.
  const std::vector<Eigen::Vector3f> pts_cov = LidarCovered(pts, *src, dense, scan_cams, o.max_depth_m, o.threads);
  const std::vector<Eigen::Vector3f> aligned_cov = LidarCovered(aligned, *src, dense, scan_cams, o.max_depth_m, o.threads);
  if (pts_cov.empty() || aligned_cov.empty()) return InvalidArgument(layout.MapPly() + ": no map point lies where the LiDAR scans reach");
  MOVEDEPTH_ASSIGN_OR_RETURN(MapAccuracy none_cov, ComputeMapAccuracy(pts_cov, ref, mo));
  MOVEDEPTH_ASSIGN_OR_RETURN(MapAccuracy al_cov, ComputeMapAccuracy(aligned_cov, ref, mo));
  nlohmann::json report = {
      {"map", layout.MapPly()}, {"input", o.input}, {"scans", scans}, {"reference_voxel_m", o.voxel_m},
      {"max_depth_m", o.max_depth_m},
      {"gt_poses", o.gt_poses.empty() ? nlohmann::json("the input's own (OXTS or synthetic)")
                                      : nlohmann::json(o.gt_poses)},
      {"reference", dense
                        ? "the synthetic drive's exact depth (every 5th frame, every 4th pixel, moving cars left out), "
                          "up to max_depth_m, moved to the world (first reconstructed camera) by the true poses, one "
                          "per voxel (their mean); 'scans' counts those frames and 'lidar_covered' means seen by "
                          "one of their cameras"
                        : "velodyne points in front of the camera, inside the image, up to max_depth_m, moved to the "
                          "world (first reconstructed camera) by the OXTS poses, one per voxel (their mean)"},
      {"no_alignment", AccuracyJson(none, pts.size())},
      {"se3_aligned", AccuracyJson(al, aligned.size())},
      {"lidar_covered_no_alignment", AccuracyJson(none_cov, pts_cov.size())},
      {"lidar_covered_se3_aligned", AccuracyJson(al_cov, aligned_cov.size())},
      {"lidar_covered", "only map points some scan could have measured: seen by its camera within max_depth_m and "
                        "inside the velodyne's vertical field of view (+2.0 .. -24.9 deg) from its position"},
      {"alignment", "se3_aligned: the map moved by the SE(3) alignment of the trajectory to the OXTS poses"},
      {"map_points", "map_points_in_set: the set's points; map_points: those used (every k-th when the set "
                     "has more than 2,000,000, each set on its own)"},
      {"units", "metres; precision = fraction of map points within the threshold of a LiDAR point; completeness "
                "= fraction of LiDAR points within the threshold of a map point"}};
  out << (dense ? "map vs dense ground-truth depth: " : "map vs LiDAR: ") << scans << (dense ? " frames, " : " scans, ")
      << ref.size() << " reference points, " << pts.size()
      << " map points\n";
  // Each set is thinned to at most MapAccuracyOptions::max_map_points on its own, so a subset can
  // use more points than the whole map did: both counts are printed.
  struct Row {
    const char* name;
    const MapAccuracy& a;
    size_t input_points;
  };
  for (const Row& r : {Row{"no alignment", none, pts.size()}, Row{"SE(3)-aligned", al, aligned.size()},
                       Row{"LiDAR-covered map points, no alignment", none_cov, pts_cov.size()},
                       Row{"LiDAR-covered map points, SE(3)-aligned", al_cov, aligned_cov.size()}}) {
    const MapAccuracy& a = r.a;
    out << "  " << r.name << " (" << r.input_points << " map points";
    if (a.map_points != r.input_points) out << ", every " << Fmt("%.0f", double(r.input_points) / a.map_points) << "th used: " << a.map_points;
    out << ")" << Fmt(": median %.3f m, mean %.3f m", a.median_m, a.mean_m);
    for (size_t i = 0; i < a.thresholds_m.size(); ++i) {
      out << Fmt(", within %.1f m: precision %.1f %%, completeness %.1f %%", a.thresholds_m[i], 100 * a.precision[i],
                 100 * a.completeness[i]);
    }
    out << "\n";
  }
  if (!o.out.empty()) MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out, report.dump(2) + "\n"));
  return Status::Ok();
}

}  // namespace movedepth
