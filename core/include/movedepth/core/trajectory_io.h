// Trajectory files.
//
// KITTI: one pose per line, the top 3x4 block of world_from_cam row-major, exactly 12 numbers.
// TUM:   "timestamp tx ty tz qx qy qz qw" (seconds, metres, Hamilton quaternion x y z w) of
//        world_from_cam; lines starting with '#' are comments.
//
// These live in core (not mapping) because the KITTI odometry source reads its ground truth with
// them and both mapping and viz, which must not depend on each other, use them.
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct TimedPose {
  double timestamp_s = 0.0;
  Pose3 world_from_cam = Pose3::Identity();
};

// Errors name the file and line (wrong count of numbers, non-numeric, degenerate rotation).
Result<std::vector<Pose3>> ReadKittiTrajectory(const std::string& path);
Status WriteKittiTrajectory(const std::string& path, const std::vector<Pose3>& world_from_cam);

Result<std::vector<TimedPose>> ReadTumTrajectory(const std::string& path);
// `header` lines are written as '#' comments first (say units and conventions there).
Status WriteTumTrajectory(const std::string& path, const std::vector<TimedPose>& poses,
                          const std::string& header = "");

}  // namespace movedepth
