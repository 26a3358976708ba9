#include "movedepth/mapping/alignment.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace movedepth {

const char* AlignmentKindName(AlignmentKind kind) {
  switch (kind) {
    case AlignmentKind::kNone: return "none";
    case AlignmentKind::kSE3: return "se3";
    case AlignmentKind::kSim3: return "sim3";
  }
  return "unknown";
}

Result<Sim3> AlignPositions(const std::vector<Eigen::Vector3d>& est,
                            const std::vector<Eigen::Vector3d>& gt, AlignmentKind kind) {
  if (est.size() != gt.size()) {
    return InvalidArgument("alignment needs corresponding positions: " + std::to_string(est.size()) +
                           " estimated vs " + std::to_string(gt.size()) + " ground truth");
  }
  if (kind == AlignmentKind::kNone) return Sim3{};
  if (est.size() < 2) return InvalidArgument("alignment needs at least 2 positions");
  Eigen::Matrix3Xd src(3, est.size()), dst(3, gt.size());
  for (size_t i = 0; i < est.size(); ++i) {
    src.col(i) = est[i];
    dst.col(i) = gt[i];
  }
  const Eigen::Matrix4d t = Eigen::umeyama(src, dst, kind == AlignmentKind::kSim3);
  Sim3 out;
  out.scale = t.topLeftCorner<3, 3>().col(0).norm();
  out.rotation = t.topLeftCorner<3, 3>() / out.scale;
  out.translation = t.topRightCorner<3, 1>();
  if (!std::isfinite(out.scale) || !out.rotation.allFinite()) {
    return InvalidArgument("alignment is degenerate (all positions coincide?)");
  }
  return out;
}

Result<AteStats> ComputeAte(const std::vector<Pose3>& est, const std::vector<Pose3>& gt,
                            AlignmentKind kind) {
  if (est.empty()) return InvalidArgument("ATE needs at least one pose");
  std::vector<Eigen::Vector3d> pe, pg;
  for (const Pose3& p : est) pe.push_back(p.translation());
  for (const Pose3& p : gt) pg.push_back(p.translation());
  MOVEDEPTH_ASSIGN_OR_RETURN(Sim3 align, AlignPositions(pe, pg, kind));
  AteStats s;
  s.alignment = kind;
  s.gt_from_est = align;
  s.count = static_cast<int>(pe.size());
  std::vector<double> err;
  double sq = 0.0;
  for (size_t i = 0; i < pe.size(); ++i) {
    err.push_back((align * pe[i] - pg[i]).norm());
    sq += err.back() * err.back();
    s.mean_m += err.back();
  }
  s.rmse_m = std::sqrt(sq / err.size());
  s.mean_m /= err.size();
  s.max_m = *std::max_element(err.begin(), err.end());
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  s.median_m = err[err.size() / 2];
  return s;
}

double PathLengthM(const std::vector<Pose3>& world_from_cam) {
  double d = 0.0;
  for (size_t i = 1; i < world_from_cam.size(); ++i) {
    d += (world_from_cam[i].translation() - world_from_cam[i - 1].translation()).norm();
  }
  return d;
}

}  // namespace movedepth
