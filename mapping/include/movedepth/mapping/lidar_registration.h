// Rigid registration of two LiDAR scans (PCL's generalized ICP, coarse to fine). Used to check a
// drive's ground-truth poses against its own LiDAR: `movedepth groundtruth --lidar-heading`.
// No PCL type appears here.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct ScanRegistrationOptions {
  double voxel_m = 0.2;      // both scans thinned to one point per voxel (the voxel's centroid)
  double min_range_m = 3.0;  // points nearer the sensor (the car itself, its shadow) are dropped
  double max_range_m = 50.0;
  // Correspondence distances of the successive stages, metres (each starts where the last ended).
  std::vector<double> stage_distances_m = {2.0, 1.0, 0.5};
  int max_iterations = 100;        // ICP iterations per stage
  double inlier_distance_m = 0.3;  // for the reported inlier fraction and RMS
};

struct ScanRegistration {
  Pose3 a_from_b = Pose3::Identity();  // maps a point of scan b into scan a's frame (metres)
  // No optimiser failure, and the finest stage moved the pose by less than 2 cm and 0.02 deg
  // (PCL's own flag is also set when a stage just runs out of iterations).
  bool converged = false;
  double inlier_fraction = 0;      // of b's thinned points within inlier_distance_m of a point of a
  double inlier_rms_m = 0;         // RMS distance of those points
  int points_a = 0, points_b = 0;  // after thinning
};

// Registers scan `b` onto scan `a` (points in each scan's own sensor frame, metres), starting
// from `initial_a_from_b`. Errors: options out of range; a scan with fewer than 100 points left
// after the range filter and thinning (message says which and how many). Nothing is shared
// between calls: safe to call from several threads on different inputs.
Result<ScanRegistration> RegisterScans(const std::vector<Eigen::Vector3f>& a,
                                       const std::vector<Eigen::Vector3f>& b,
                                       const Pose3& initial_a_from_b,
                                       const ScanRegistrationOptions& options = {});

}  // namespace movedepth
