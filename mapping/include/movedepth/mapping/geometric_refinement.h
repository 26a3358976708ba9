// Geometric pose refinement: sparse feature tracks and two-view geometry replace the pose
// network's rotation and translation direction, an OdometryRefinement stage of MetricOdometry.
//
// Per frame pair (t-1, t):
//   1. Corners (Shi-Tomasi) on frame t-1, spread over a grid of buckets, tracked into frame t with
//      pyramidal Lucas-Kanade and checked backwards (forward-backward error below fb_max_error_px).
//   2. The essential matrix (5-point RANSAC) of the tracks and its decomposition (cheirality):
//      R and the unit direction of t, cam_prev_from_cam_cur.
//   3. The step length stays the odometry's where a known speed set it (speed x dt): monocular
//      geometry has no scale. Otherwise (step_from_depth) the tracks triangulated against the
//      written depth give it, smoothed over the neighbouring frames.
//   4. Degenerate cases, with the reason recorded per frame: a static frame keeps the identity;
//      too few tracks (low texture) or a geometric rotation / direction that disagrees grossly
//      with the network's (a failed estimate, never a jump) keep the network pose (except a
//      network direction that is also off the last geometric step's: direction_continuity); a median flow
//      below min_parallax_px or too few essential-matrix inliers (slow driving, pure rotation)
//      take the rotation from a pure-rotation fit of the tracks and the direction from the
//      network (kGeometryRotation), or the network pose when that fit does not explain them.
//   5. Tracks live on for the bundle adjustment: corners are detected afresh on every frame (KLT
//      positions carried over many frames drift), and a corner within 1 px of where an inlier
//      track of the previous pair arrived continues that track (a track ends at a static,
//      low-texture or failed pair).
//   6. With ba_window >= 3, Refine runs a sliding-window bundle adjustment (Ceres) over the
//      chained poses: in each window of ba_window frames the first pose is fixed, tracks seen at
//      least ba_min_track_length times are triangulated and adjusted with the poses (Huber
//      reprojection error), consecutive camera centres keep the odometry's metric step (a prior
//      with sigma ba_step_sigma), frames the tracks do not determine (network, rotation-only) keep
//      their pose-network edge as a prior, and a stop shares its predecessor's pose. A window with
//      too few points, an unusable solve, an RMS above ba_max_rms_px or a step turned by more than
//      ba_max_correction_deg is discarded (the pairwise poses stay), noted per frame.
//   7. Refine rewrites the consecutive edges with the geometric poses (a tighter rotation sigma)
//      and re-chains world_from_cam. ReplacesPose tells the odometry not to make the network's
//      skip edges over geometric frames (they would pull the geometry back towards the network's
//      rotation), so the pose network is not run for them either.
// Frames: the images and intrinsics of OdometryFrame (BGR, pixels). Units: pixels, radians,
// metres. OpenCV types stay in the implementation; nothing throws.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "movedepth/core/sparse_depth.h"
#include "movedepth/mapping/odometry.h"

namespace movedepth {

struct GeometricRefinementOptions {
  int max_features = 500;            // corners detected per frame
  int grid_cols = 8, grid_rows = 3;  // buckets: at most max_features / (cols x rows) each
  double min_corner_distance_px = 8;
  double corner_quality = 0.005;     // Shi-Tomasi quality level (relative to the best corner)
  int klt_window_px = 21;
  int klt_levels = 3;
  double fb_max_error_px = 1.0;      // forward-backward tracking check
  double ransac_threshold_px = 1.0;  // essential-matrix inlier distance
  int min_inliers = 30;
  double min_parallax_px = 1.0;      // median flow after removing the rotation, below: no baseline
  double max_rotation_gap_deg = 5.0; // geometric vs network rotation, above: rejected
  double max_direction_gap_deg = 45; // geometric vs network translation direction, above: rejected
  // ... unless the network's direction is itself off the last geometric step's (a geometric pair
  // within the previous continuity_frames frames) by more than max_direction_gap_deg while the
  // geometric one agrees with that step within it: a car's direction of travel does not turn by
  // tens of degrees in a frame, so the network's is the failed estimate (measured: a pose network
  // that reads the motion's sign from its images sometimes returns KITTI's forward motion reversed,
  // 11 of 143 frames; README session 31). false = the network always wins the disagreement.
  bool direction_continuity = true;
  int continuity_frames = 5;
  // The step length where no speed set it (the camera-height scale x PoseNet's translation): from
  // the depth instead. A geometric pair's inlier tracks are triangulated with its pose at unit
  // baseline; the written (metric) depth of the current frame at the same pixels, over that
  // depth, is the pair's step in metres (median over the tracks with a de-rotated flow of at least
  // step_min_parallax_px and a written depth of 1 m to step_max_depth_m; at least
  // step_min_points of them). Each moving frame's step is then scaled by the median of
  // (that step / the odometry's) over the frames within step_window on either side (all frames
  // with an estimate where none is that near), before the bundle adjustment, which keeps it as
  // its step prior. A pair without parallax (GeometricFrameInfo::no_parallax: slow, or stopped
  // while PoseNet still reports motion) takes its own estimate, from every track and the
  // network's direction, unsmoothed (at most the smoothed factor of its neighbours). So the
  // translation follows the depth's scale (the road's camera height) and not PoseNet's units,
  // which on real images are not its DepthNet's (README, session 32). Frames whose step a known
  // speed set (scale source `speed`) are left as they are (a skip edge over one and a scaled
  // frame takes the length-weighted factor), and so is a frame whose factor is within
  // step_disagreement of 1: there PoseNet and the depth agree (cruising on the synthetic drives
  // the factor stayed within 0.97-1.07). false = the odometry's step.
  bool step_from_depth = true;
  double step_disagreement = 0.1;
  double step_min_parallax_px = 3.0;
  double step_max_depth_m = 30.0;
  int step_min_points = 20;
  int step_window = 7;
  double sigma_rotation_rad = 0.0005;  // rotation sigma of a geometric edge in the pose graph
  double image_scale = 1.0;          // frames are resized by this before tracking (speed)
  // Windowed bundle adjustment (0 = off, else >= 3 frames): see the header comment, step 6.
  // On by default: on turning drives it halved the heading and trajectory errors (README).
  int ba_window = 7;
  int ba_stride = 2;                 // a window ends every ba_stride frames (and at the last frame)
  int ba_min_track_length = 3;       // observations of a track inside the window to use it
  double ba_huber_px = 1.0;          // robust loss scale of the reprojection error
  double ba_step_sigma = 0.02;       // sigma of the step-length prior, fraction of the step (+5 mm)
  int ba_max_iterations = 10;
  double ba_max_correction_deg = 2.0;  // a window that turns a step by more is rejected
  double ba_max_rms_px = 2.0;          // a window whose final reprojection RMS is above is rejected

  Status Validate(const std::string& context = "geometry") const;
};

// kGeometryRotation: no usable baseline (slow, pure rotation, a failed essential matrix): the
// rotation from a pure-rotation fit of the tracks, the translation direction from the network.
enum class PoseSource { kNetwork, kGeometry, kGeometryRotation, kStatic };
const char* PoseSourceName(PoseSource source);  // "network" | "geometry" | "geometry_rotation" | "static"

// What the refinement decided for one frame (frame 0: network, no pair).
struct GeometricFrameInfo {
  PoseSource source = PoseSource::kNetwork;
  int tracks = 0, inliers = 0;
  bool bundle_adjusted = false;  // the pose came out of an accepted bundle-adjustment window
  std::string bundle_adjustment_note;  // why the last window ending here was not used
  double median_flow_px = 0;
  bool no_parallax = false;  // the median flow was below min_parallax_px (a rotation-only fit was tried)
  std::string reason;  // why the network pose was kept ("" where geometry was used)
};

// Which tracks TriangulatedDepth keeps.
struct SparseDepthOptions {
  int min_observations = 3;     // frames a track was seen in (the pairs the geometry used)
  double min_angle_deg = 1.0;   // largest angle between its rays: below, the depth is too uncertain
  double max_error_px = 1.0;    // reprojection error in every frame (tracking resolution)
  double min_depth_m = 1.0, max_depth_m = 80.0;

  // Ranges; messages name `context`.sparse_<key> (the reconstruct YAML's geometry.sparse_* keys).
  Status Validate(const std::string& context = "geometry") const;
};

class GeometricRefinement : public OdometryRefinement {
 public:
  // `options` must be valid (Validate).
  explicit GeometricRefinement(const GeometricRefinementOptions& options);
  ~GeometricRefinement() override;

  std::string name() const override { return "geometry"; }
  Status Observe(int frame, const OdometryFrame& observation, const OdometryTrack& track) override;
  Status Refine(OdometryTrack* track) override;
  bool ReplacesPose(int frame) const override;

  const std::vector<GeometricFrameInfo>& frames() const;
  // Where ReplacesPose(frame): the pair (frame - 1, frame)'s geometric cam_prev_from_cam_cur,
  // rotation from the tracks and a unit translation (the essential matrix's direction, or the
  // network's for kGeometryRotation); std::nullopt otherwise. Set by Observe(frame), before any
  // bundle adjustment.
  std::optional<Pose3> PairwisePose(int frame) const;
  // Every track seen in at least o.min_observations frames, triangulated (linear, from all its
  // observations) with `world_from_cam` (one per observed frame, metres: e.g. the pose graph's
  // result), kept where it passes o's checks, and listed in each frame that saw it: its pixel in
  // the input image and its depth there. The weight is the ray angle over o.min_angle_deg, at most
  // 4. One list per observed frame; a world_from_cam of the wrong size gives empty lists.
  SparseDepthFrames TriangulatedDepth(const std::vector<Pose3>& world_from_cam, const SparseDepthOptions& o) const;
  // Per frame, the factor step_from_depth scaled its step by (0 where it did not: off, a static
  // frame, a step a known speed set, no estimate in the video, a factor within step_disagreement
  // of 1). A skip edge over scaled frames takes their length-weighted factor. Set by Refine.
  const std::vector<double>& step_factors() const;
  double tracking_seconds() const;  // total time spent in Observe
  double bundle_adjustment_seconds() const;  // total time spent adjusting windows in Refine
  int bundle_adjustment_windows() const;     // windows solved and accepted

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace movedepth
