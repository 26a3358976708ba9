// Bundle adjustment of a window of camera poses and sparse points (internal to mapping/; Ceres
// stays in the .cc). Used by GeometricRefinement's sliding window; tested on its own.
//
// Poses are world_from_cam (camera x right, y down, z forward; metres); points are in the world
// frame; observations in pixels of one pinhole camera. Residuals:
//   - reprojection of every observation, Huber-robust with scale huber_px (pixels);
//   - step priors: the distance between two camera centres (the metric scale: speed x dt, or the
//     network's metric step), (|c_b - c_a| - length_m) / sigma_m;
//   - relative-pose priors a_from_b (rotation sigma in radians, translation sigma in metres), for
//     frames whose pose the tracks do not determine alone.
// Gauge: frames marked fixed keep their pose; a frame with shares_pose_with = j >= 0 uses frame
// j's pose (a stop: it cannot drift). Nothing throws; a problem with no free pose is an error.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct BaCamera {
  double fx = 1, fy = 1, cx = 0, cy = 0;
};

struct BaObservation {
  int frame = 0;
  int point = 0;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();
};

struct BaStepPrior {
  int a = 0, b = 1;
  double length_m = 0;
  double sigma_m = 0.01;
};

struct BaRelativePrior {
  int a = 0, b = 1;
  Pose3 a_from_b = Pose3::Identity();
  double sigma_translation_m = 0.05;
  double sigma_rotation_rad = 0.005;
};

struct BundleAdjustmentProblem {
  BaCamera camera;
  std::vector<Pose3> world_from_cam;    // in/out, one per frame
  std::vector<bool> fixed;              // per frame (empty: none fixed)
  std::vector<int> shares_pose_with;    // per frame, -1 or an earlier frame (empty: none)
  std::vector<Eigen::Vector3d> points;  // in/out, world frame
  std::vector<BaObservation> observations;
  std::vector<BaStepPrior> steps;
  std::vector<BaRelativePrior> relatives;
};

struct BundleAdjustmentOptions {
  double huber_px = 1.0;
  int max_iterations = 15;
  int threads = 1;
};

struct BundleAdjustmentSummary {
  bool usable = false;
  int iterations = 0;
  double initial_rms_px = 0, final_rms_px = 0;  // reprojection RMS over all observations
  int observations_within_huber = 0;            // after the solve
};

Result<BundleAdjustmentSummary> SolveBundleAdjustment(const BundleAdjustmentOptions& options,
                                                      BundleAdjustmentProblem* problem);

// Linear (DLT) triangulation of one point from its observations (frames index world_from_cam),
// refined by nothing; false when the rays are (nearly) parallel, the point is behind a camera or
// nearer than min_depth_m, or any reprojection exceeds max_error_px.
bool TriangulatePoint(const BaCamera& camera, const std::vector<Pose3>& world_from_cam,
                      const std::vector<BaObservation>& observations, double min_depth_m,
                      double max_error_px, Eigen::Vector3d* point);

}  // namespace movedepth
