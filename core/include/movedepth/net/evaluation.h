// Depth evaluation of a trained model on a KITTI-raw-layout drive: real KITTI (velodyne ground
// truth by the Eigen protocol) or a synthetic sequence (dense ground truth, frame kinds, moving
// objects). Reports mono, MVS with a fixed range, MVS with velocity guidance, and the learned
// fusion side by side (never an oracle).
#pragma once

#include <map>
#include <string>

#include "movedepth/core/depth_metrics.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct EvalOptions {
  std::string model;  // movedepth checkpoint
  std::string input;  // drive folder
  std::string split;  // optional Eigen split file: evaluate only its frames of this drive
  std::string gt = "auto";   // auto | velodyne | dense
  GtDepthConvention convention = GtDepthConvention::kLidarForward;  // velodyne GT value
  std::string crop = "auto";  // auto (garg for velodyne, none for dense) | garg | none
  bool median_scaling = true;
  double min_depth = 1e-3, max_depth = 80.0;
  int stride = 1;                 // dense GT: every n-th frame
  double fixed_half_width = 0.3;  // the fixed-range MVS ablation (s, profile's range form)
  // Velocity guidance from the frames' known speed x dt (metres per frame, as reconstruct does
  // where the input has a speed) instead of velocity_ratio x |t| of PoseNet (paper rule only).
  bool known_speed = false;
  // The multi-view source of frame t is frame t - source_gap (nearer at the drive's start). The
  // report gives PoseNet's translation per frame: comparing gaps shows whether it follows the
  // baseline. Where the drive has ground-truth poses (OXTS: KITTI raw, synthetic drives) the
  // report also scores PoseNet's pose of each pair against them (JSON `pose_vs_truth`: rotation
  // angles and error in degrees, translation in metres via velocity_ratio, stops vs cruising).
  int source_gap = 1;
  // Source by travelled distance (> 0): the most recent earlier frame at least this many metres
  // back (known speed x dt summed over the frames between), at most source_gap frames back (the
  // farthest where none reaches it, e.g. at a stop). Needs the input's speed (OXTS, synthetic).
  double min_baseline_m = 0.0;
  // Ablation: the cost volume warps with the ground-truth pose of the pair (where the drive has
  // one; OXTS, synthetic), its translation in network units = metres / velocity_ratio, and the
  // velocity guidance takes the true metres. Answers whether the multi-view branch is limited by
  // PoseNet or by itself. The report's PoseNet figures stay PoseNet's.
  bool truth_pose = false;
  // The cost volume warps with the poses of a trajectory file (KITTI format, world_from_cam, one
  // line per frame of the input: e.g. reconstruct's trajectory_kitti.txt of the same input),
  // translation in network units = metres / velocity_ratio, the velocity guidance the file's metres:
  // a model adapted with AdaptOptions::geometric_source_pose reads its cost volume that way.
  // Empty = PoseNet's pose. Not with truth_pose.
  std::string cost_volume_poses;
  // Ablation: the cost volume's source image is a frame from another place (frame t + N/2, modulo
  // the drive's N frames), warped with the ground-truth pose of the true pair (t - source_gap, t):
  // PoseNet and the range see the true pair. If the MVS depth does not change, the branch does
  // not read its source. Needs ground-truth poses.
  bool wrong_source = false;
  // Ablation, offline: a two-sided cost volume, frames t - gap and t + gap (the mean of both
  // correlations; the range from t - gap). Frames without a later one stay one-sided. With
  // truth_pose the later frame's pose is the ground truth's too.
  bool two_sided = false;
  // Test-time mirroring of every estimate (EstimateOptions::flip_average; ~2x the network time).
  bool flip_average = false;
  int threads = 2;
  bool progress = true;
  std::string command_line;  // recorded in the JSON
};

struct EvalReport {
  // "<mode>/<group>" -> metrics averaged over images; modes mono, mvs_fixed, mvs, fused; groups
  // all, cruising, slow_static, moving_frames, moving_pixels (synthetic only for the last four).
  std::map<std::string, DepthMetrics> metrics;
  std::string json;   // every number, the conventions and the command
  std::string table;  // human-readable summary
};

Result<EvalReport> EvaluateDepth(const EvalOptions& options);

}  // namespace movedepth
