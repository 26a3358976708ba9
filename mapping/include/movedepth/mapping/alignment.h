// Trajectory alignment and absolute trajectory error (ATE).
//
// Positions are camera centres in metres (the translation of world_from_cam). Alignment finds the
// transform gt_from_est that best maps estimated positions onto ground truth in the least-squares
// sense (Umeyama 1991, via Eigen::umeyama): SE(3) (rotation + translation) or Sim(3) (plus one
// scale, reported).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

enum class AlignmentKind { kNone, kSE3, kSim3 };
const char* AlignmentKindName(AlignmentKind kind);

struct Sim3 {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
};

// gt ≈ result * est. Needs >= 3 non-collinear points for a unique rotation; fails on size
// mismatch or fewer than 2 points (kNone returns identity).
Result<Sim3> AlignPositions(const std::vector<Eigen::Vector3d>& est,
                            const std::vector<Eigen::Vector3d>& gt, AlignmentKind kind);

struct AteStats {
  AlignmentKind alignment = AlignmentKind::kNone;
  Sim3 gt_from_est;     // the alignment used
  int count = 0;        // number of pose pairs
  double rmse_m = 0.0;  // root mean square of position errors after alignment
  double mean_m = 0.0;
  double median_m = 0.0;
  double max_m = 0.0;
};

// ATE over corresponding poses (same index = same time).
Result<AteStats> ComputeAte(const std::vector<Pose3>& est_world_from_cam,
                            const std::vector<Pose3>& gt_world_from_cam, AlignmentKind kind);

// Sum of distances between consecutive camera centres, metres.
double PathLengthM(const std::vector<Pose3>& world_from_cam);

}  // namespace movedepth
