// Trajectory metrics as the field reports them (evo's RPE, the KITTI odometry devkit's segment
// errors) and timestamp association of TUM trajectories.
//
// All poses are world_from_cam, metres; index i of `est` and `gt` is the same instant (associate
// first for TUM files). Rotation errors are angles of the residual rotation. Nothing here prints.
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"

namespace movedepth {

struct ErrorStats {
  int count = 0;
  double rmse = 0, mean = 0, median = 0, max = 0;
};
// Fails on an empty vector.
Result<ErrorStats> SummarizeErrors(std::vector<double> errors);

// Relative pose error over `delta` frames: E_i = (gt_i^-1 gt_{i+delta})^-1 (est_i^-1 est_{i+delta}),
// for every i. Translation |t(E)| in metres, rotation angle(E) in degrees (evo's "full" RPE).
struct RpeStats {
  int delta_frames = 1;
  ErrorStats translation_m, rotation_deg;
};
Result<RpeStats> ComputeRpe(const std::vector<Pose3>& est, const std::vector<Pose3>& gt, int delta_frames);

// KITTI odometry devkit segment errors: from every `step_frames`-th first frame, for each segment
// length L (metres of ground-truth path), the first frame whose path distance exceeds L; the
// error of the relative pose over that segment, translation norm / L and rotation angle / L,
// averaged over all segments of all lengths (the devkit's headline numbers).
struct SegmentLengthErrors {
  double length_m = 0;
  int segments = 0;        // 0: the drive is shorter than this length
  double t_err_pct = 0;    // mean translation error, % of the length
  double r_err_deg_per_100m = 0;
};
struct SegmentErrors {
  std::vector<SegmentLengthErrors> per_length;
  int segments = 0;        // over all lengths
  double t_err_pct = 0;    // mean over all segments (devkit: sum of errors / number of segments)
  double r_err_deg_per_100m = 0;
};
// The devkit's lengths, and a short-drive variant (not comparable with published KITTI numbers).
std::vector<double> KittiSegmentLengths();       // 100, 200, ..., 800 m
std::vector<double> ShortSegmentLengths();       // 10, 20, 50 m
Result<SegmentErrors> ComputeSegmentErrors(const std::vector<Pose3>& est, const std::vector<Pose3>& gt,
                                           const std::vector<double>& lengths_m, int step_frames = 10);

// Matches each estimated pose to the ground-truth pose nearest in time (after adding `offset_s` to
// the estimated timestamps), within `max_difference_s`; each ground-truth pose is used at most
// once (greedy, closest pairs first, as the TUM benchmark's associate.py). Fails when nothing
// matches.
struct Association {
  std::vector<Pose3> est, gt;    // matched pairs, in estimated-time order
  std::vector<double> timestamps_s;  // the estimated timestamps of the pairs
  int unmatched_est = 0;
};
Result<Association> AssociateByTimestamp(const std::vector<TimedPose>& est, const std::vector<TimedPose>& gt,
                                         double max_difference_s = 0.01, double offset_s = 0.0);

}  // namespace movedepth
