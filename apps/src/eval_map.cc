// `movedepth eval-map`: a reconstruct output folder's map against the drive's LiDAR scans.
#include <nlohmann/json.hpp>

#include "format_util.h"
#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_layout.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/map_metrics.h"

namespace movedepth {
namespace {

// LiDAR points the camera saw (in front, inside the image, up to max_depth_m), in the world of the
// reconstruction (the first kept camera), thinned to one point per voxel_m cube.
Result<std::vector<Eigen::Vector3f>> ReferencePoints(const KittiRawSource& src, const std::vector<int>& indices,
                                                     const EvalMapOptions& o, int* scans) {
  const Intrinsics k = src.intrinsics();
  const Pose3 cam_from_velo = src.calibration().RectFromVelo(src.camera());
  const std::optional<Pose3> first = src.GroundTruthWorldFromCam(indices.front());
  if (!first) return NotFound(src.Describe() + ": no ground-truth poses (OXTS) to place the scans");
  const Pose3 world0_from_gtworld = first->inverse();
  std::vector<MapPoint> seen;
  *scans = 0;
  for (int idx : indices) {
    const std::string path = src.VelodynePath(idx);
    if (!FileExists(path)) continue;
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector4f> scan, ReadVelodyneScan(path));
    const std::optional<Pose3> pose = src.GroundTruthWorldFromCam(idx);
    if (!pose) continue;
    ++*scans;
    const Pose3 world_from_cam = world0_from_gtworld * *pose;
    for (const Eigen::Vector4f& p : scan) {
      const Eigen::Vector3d x = cam_from_velo * p.head<3>().cast<double>();
      if (!(x.z() > 0.5) || x.z() > o.max_depth_m) continue;
      const Eigen::Vector2d uv = k.Project(x);
      if (uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > k.width - 0.5 || uv.y() > k.height - 0.5) continue;
      MapPoint q;
      q.position = (world_from_cam * x).cast<float>();
      q.confidence = 1;
      seen.push_back(q);
    }
  }
  if (*scans == 0) return NotFound(src.Describe() + ": none of the reconstructed frames has a velodyne scan");
  // One point per voxel (the voxel's mean), by the map's own downsampling.
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> thinned, DownsampleMap(seen, o.voxel_m));
  std::vector<Eigen::Vector3f> out;
  out.reserve(thinned.size());
  for (const MapPoint& p : thinned) out.push_back(p.position);
  return out;
}

nlohmann::json AccuracyJson(const MapAccuracy& a) {
  nlohmann::json j = {{"map_points", a.map_points}, {"reference_points", a.reference_points},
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
  int scans = 0;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3f> ref, ReferencePoints(*src, summary.source_indices, o, &scans));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> map, ReadPly(layout.MapPly()));
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(map.size());
  for (const MapPoint& p : map) pts.push_back(p.position);
  // The trajectory's SE(3) alignment to the ground truth, applied to the map as well.
  std::vector<Pose3> gt;
  const Pose3 g0 = src->GroundTruthWorldFromCam(summary.source_indices.front())->inverse();
  for (int idx : summary.source_indices) gt.push_back(g0 * *src->GroundTruthWorldFromCam(idx));
  MOVEDEPTH_ASSIGN_OR_RETURN(AteStats se3, ComputeAte(est, gt, AlignmentKind::kSE3));
  std::vector<Eigen::Vector3f> aligned;
  aligned.reserve(pts.size());
  for (const Eigen::Vector3f& p : pts) aligned.push_back((se3.gt_from_est * p.cast<double>()).cast<float>());
  MapAccuracyOptions mo;
  MOVEDEPTH_ASSIGN_OR_RETURN(MapAccuracy none, ComputeMapAccuracy(pts, ref, mo));
  MOVEDEPTH_ASSIGN_OR_RETURN(MapAccuracy al, ComputeMapAccuracy(aligned, ref, mo));
  nlohmann::json report = {
      {"map", layout.MapPly()}, {"input", o.input}, {"scans", scans}, {"reference_voxel_m", o.voxel_m},
      {"max_depth_m", o.max_depth_m},
      {"reference", "velodyne points in front of the camera, inside the image, up to max_depth_m, moved to the "
                    "world (first reconstructed camera) by the OXTS poses, one per voxel (their mean)"},
      {"no_alignment", AccuracyJson(none)},
      {"se3_aligned", AccuracyJson(al)},
      {"alignment", "se3_aligned: the map moved by the SE(3) alignment of the trajectory to the OXTS poses"},
      {"units", "metres; precision = fraction of map points within the threshold of a LiDAR point; completeness "
                "= fraction of LiDAR points within the threshold of a map point"}};
  out << "map vs LiDAR: " << scans << " scans, " << ref.size() << " reference points, " << none.map_points
      << " map points used\n";
  for (const auto& [name, a] : {std::pair<const char*, const MapAccuracy&>{"no alignment", none}, {"SE(3)-aligned", al}}) {
    out << "  " << name << Fmt(": median %.3f m, mean %.3f m", a.median_m, a.mean_m);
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
