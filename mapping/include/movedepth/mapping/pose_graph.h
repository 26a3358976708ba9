// Pose-graph smoothing of a trajectory (Ceres, in the shape of Ceres' pose_graph_3d example).
//
// Nodes are world_from_cam poses (metres; orientation on the quaternion manifold). An edge
// measures cam_a_from_cam_b between frames a < b (consecutive or skip edges from the front end, or
// zero motion while the camera is static) with per-axis standard deviations; all edges go through
// a robust (Huber) loss. The first pose is held fixed. Ceres types stay in the implementation.
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct PoseGraphEdge {
  int a = 0, b = 1;                            // frame indices
  Pose3 a_from_b = Pose3::Identity();          // measured relative pose, metres
  double sigma_translation_m = 0.05;           // standard deviations of the measurement
  double sigma_rotation_rad = 0.005;
};

struct PoseGraphOptions {
  double huber_delta = 1.0;  // in units of sigma
  int max_iterations = 100;
  int window = 0;            // > 0: sliding-window mode, optimise windows of this many frames
};

struct PoseGraphSummary {
  double initial_cost = 0, final_cost = 0;
  int iterations = 0;
  double seconds = 0;
  bool converged = false;
  std::string message;
};

// Optimises `world_from_cam` in place. Fails on edges naming missing frames or a non-positive sigma.
Result<PoseGraphSummary> OptimizePoseGraph(std::vector<Pose3>& world_from_cam,
                                           const std::vector<PoseGraphEdge>& edges,
                                           const PoseGraphOptions& options = {});

}  // namespace movedepth
