// Metric odometry: the stage between the learned front end and the map.
//
// Input, one frame at a time (streaming, in frame order): what the front end measured for the
// frame (relative pose in network units, fused depth in network units, mean uncertainty), its
// timestamp and known speed (if any). Output: metric `world_from_cam` for every frame (metres,
// world = the first camera: x right, y down, z forward), the per-frame metres-per-network-unit
// and where it came from, static flags and the pose-graph edges; `Finish` smooths the chain with
// the Ceres pose graph (mapping/pose_graph.h).
//
// Per frame:
//   1. Scale estimate: known speed (scale = speed * dt / |t_units|, only above static_speed_mps),
//      else camera height over a RANSAC ground plane fitted to the fused depth
//      (scale = camera_height_m / plane height). `scale_source` restricts which cues are used.
//   2. Running scale = median of the last `smoothing_window` estimates; before the first
//      estimate, `fallback_metres_per_unit` (set it from the model profile's velocity_ratio).
//   3. Metric relative motion: with a known speed the network gives the direction and the speed
//      the length (speed * dt); otherwise the translation is scaled by the running scale.
//   4. Static frame: the known speed (else the estimated speed) below static_speed_mps. A static
//      frame's motion is the identity and its edge is stiff (static sigmas).
//   4b. Depth scale: the camera-height scale is estimated on every frame with a ground plane; the
//      depth is written with the motion scale or, where the two disagree (DepthScalePolicy), with
//      the camera-height scale, so that depth and translation each follow their own cue.
//   5. Edges: (t-1, t) with a translation sigma that grows with the step and the uncertainty,
//      sigma_t = base + per_m * step * (uncertainty_offset + mean U); optionally skip edges
//      (t-2, t) from the pose network on that pair, their length the sum of the two metric steps
//      (only between moving frames, and not over frames a refinement re-poses).
//
// Refinements (e.g. feature tracks + bundle adjustment) plug in as `OdometryRefinement`s: they
// observe every frame and may rewrite the chain and edges before the pose graph runs.
//
// Errors: invalid options (Validate), frames out of time order, a failed skip-edge query, and
// pose-graph failures come back as Status; nothing throws.
#pragma once

#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"
#include "movedepth/mapping/pose_graph.h"
#include "movedepth/mapping/scale.h"

namespace movedepth {

// Which cues may set the metric scale.
enum class ScaleSourcePolicy {
  kAuto,          // the known speed where a frame has one, else camera height
  kSpeed,         // only the known speed (frames without one keep the running scale)
  kCameraHeight,  // only camera height (a known speed is ignored, also for the translation length)
};
const char* ScaleSourcePolicyName(ScaleSourcePolicy policy);  // "auto" | "speed" | "camera_height"
Result<ScaleSourcePolicy> ParseScaleSourcePolicy(const std::string& name);

// Which scale the written (metric) depth takes.
enum class DepthScalePolicy {
  kAuto,          // the motion scale, unless the camera-height scale disagrees with it by more
                  // than depth_scale_disagreement (then camera height: the depth network and the
                  // pose network disagree on units, and the road is what the depth sees)
  kMotion,        // always the motion scale (speed, else camera height, else fallback)
  kCameraHeight,  // always the camera-height scale where one exists
};
const char* DepthScalePolicyName(DepthScalePolicy policy);  // "auto" | "motion" | "camera_height"

// Where one frame's metres-per-unit came from.
enum class FrameScaleSource {
  kSpeed,         // this frame's known speed
  kCameraHeight,  // this frame's ground plane
  kRunning,       // no estimate of its own: the running median of earlier frames
  kFallback,      // no estimate yet at all: fallback_metres_per_unit
};
const char* FrameScaleSourceName(FrameScaleSource source);  // "speed" | "camera_height" | "running" | "fallback"

struct OdometryOptions {
  ScaleSourcePolicy scale_source = ScaleSourcePolicy::kAuto;
  double camera_height_m = 1.65;      // camera centre above the road, metres (KITTI: 1.65)
  double static_speed_mps = 0.3;      // below this (known or estimated) the camera is static
  int smoothing_window = 15;          // frames in the running median of the scale
  double fallback_metres_per_unit = 30.0;  // before any estimate (the model profile's velocity_ratio)
  double ground_plane_resize = 0.5;   // the depth is resized by this before the plane fit (speed)
  GroundPlaneOptions ground_plane;
  DepthScalePolicy depth_scale = DepthScalePolicy::kAuto;
  double depth_scale_disagreement = 0.15;  // |camera-height scale / motion scale - 1| above: kAuto uses height

  bool skip_edges = true;             // (t-2, t) edges from the pose network
  bool pose_graph = true;             // smooth with the pose graph in Finish (needs >= 3 frames)
  PoseGraphOptions pose_graph_options;

  // Edge standard deviations (metres, radians).
  double static_sigma_translation_m = 0.002;
  double static_sigma_rotation_rad = 0.0005;
  double sigma_translation_base_m = 0.02;
  double sigma_translation_per_m = 0.1;   // per metre of step, times (uncertainty_offset + mean U)
  double uncertainty_offset = 0.5;
  double sigma_rotation_rad = 0.004;
  double skip_sigma_translation_base_m = 0.03;
  double skip_sigma_rotation_rad = 0.006;

  // Fails naming the first field out of range (`context` prefixes the message, e.g. a YAML path).
  Status Validate(const std::string& context = "odometry") const;
};

// What the front end measured for one frame.
struct OdometryFrame {
  double timestamp_s = 0;
  std::optional<double> known_speed_mps;           // metres/second, where the input (or a log) has it
  Pose3 cam_prev_from_cam_cur_units = Pose3::Identity();  // network units; ignored for the first frame
  cv::Mat depth_units;                             // CV_32F fused depth, network units (ground plane)
  Intrinsics intrinsics;                           // of depth_units
  double mean_uncertainty = 0;                     // mean U in [0, 1]
  cv::Mat image;                                   // optional BGR frame (for refinements)
  // Optional CV_8U mask at the image size: 0 where features must not be used (moving objects,
  // untrusted depth), anything else usable. Empty: everything usable.
  cv::Mat feature_mask;
};

// Per-frame outcome of AddFrame.
struct OdometryFrameRecord {
  double timestamp_s = 0;
  std::optional<double> known_speed_mps;
  double metres_per_unit = 0;       // the motion scale: metres per network unit of PoseNet's translation
  FrameScaleSource scale_source = FrameScaleSource::kFallback;
  std::optional<double> scale_estimate;  // this frame's own estimate, if any
  // The camera-height scale (running median of the ground-plane estimates; 0 before the first)
  // and the scale the metric depth is written with (see DepthScalePolicy).
  double height_metres_per_unit = 0;
  double depth_metres_per_unit = 0;
  bool depth_from_height = false;  // depth_metres_per_unit is the camera-height scale
  double front_end_speed_mps = 0;   // metric step / dt before the pose graph
  bool is_static = false;
  double mean_uncertainty = 0;
  // Where the relative pose (t-1, t) came from: "network" | "static" | what a refinement set
  // (e.g. "geometry"), with its inlier count and, where it fell back, the reason.
  std::string pose_source = "network";
  int pose_inliers = 0;
  std::string pose_note;
};

// The chained trajectory and its constraints: what refinements and the pose graph work on.
struct OdometryTrack {
  std::vector<Pose3> world_from_cam;  // metres
  std::vector<OdometryFrameRecord> frames;
  std::vector<PoseGraphEdge> edges;
  int skip_edges = 0;
};

struct OdometryResult {
  OdometryTrack track;  // world_from_cam after the pose graph (if it ran)
  std::optional<PoseGraphSummary> pose_graph;
  int speed_estimates = 0, height_estimates = 0;
  // "speed" if any frame's scale came from its speed, else "camera_height", else "fallback_ratio".
  std::string scale_source;
  int static_frames() const;
};

// A later stage that refines the chain before the pose graph (e.g. bundle adjustment).
class OdometryRefinement {
 public:
  virtual ~OdometryRefinement() = default;
  virtual std::string name() const = 0;
  // Called for every frame after the odometry has added its record, pose and (t-1, t) edge, and
  // before any skip edge (index into the track).
  virtual Status Observe(int frame, const OdometryFrame& observation, const OdometryTrack& track) = 0;
  // Whether Refine will replace the pose of `frame` (its (t-1, t) edge) with its own: the pose
  // network's skip edges over such frames are then not made (nor is the network asked for them).
  virtual bool ReplacesPose(int frame) const { return false; }
  // Rewrites poses / edges / records of the whole track.
  virtual Status Refine(OdometryTrack* track) = 0;
};

// The pose network on (t-2, t): cam_prev2_from_cam_cur in network units. Asked for only when a
// skip edge will be added.
using SkipPoseQuery = std::function<Result<Pose3>()>;

class MetricOdometry {
 public:
  // `options` must be valid (checked by Create).
  static Result<std::unique_ptr<MetricOdometry>> Create(const OdometryOptions& options);

  void AddRefinement(std::unique_ptr<OdometryRefinement> refinement);

  // The metric translation (metres) the front end may use for velocity guidance of this frame:
  // known speed x dt to the previous frame, where the scale policy uses speed; nullopt otherwise
  // (also for the first frame).
  std::optional<double> KnownTranslationM(double timestamp_s, const std::optional<double>& known_speed_mps) const;

  // Adds the next frame; `skip_pose` may be empty (no skip edge). Returns its record.
  Result<OdometryFrameRecord> AddFrame(const OdometryFrame& frame, const SkipPoseQuery& skip_pose = {});

  const OdometryTrack& track() const { return track_; }
  int num_frames() const { return static_cast<int>(track_.frames.size()); }

  // Runs the refinements, then the pose graph (when enabled and >= 3 frames). Call once.
  Result<OdometryResult> Finish();

 private:
  explicit MetricOdometry(const OdometryOptions& options);
  bool UsesSpeed(const std::optional<double>& speed) const;
  // The skip edge (t-2, t) of frame n (step_m: its metric (t-1, t) step), if one is due.
  Status AddSkipEdge(int n, double step_m, double u_factor, const SkipPoseQuery& skip_pose);

  OdometryOptions options_;
  ScaleSmoother smoother_;
  ScaleSmoother height_smoother_;  // camera-height estimates only (the depth's own scale)
  OdometryTrack track_;
  std::vector<std::unique_ptr<OdometryRefinement>> refinements_;
  bool prev_edge_static_ = true;
  double prev_edge_m_ = 0;
  int speed_estimates_ = 0, height_estimates_ = 0;
  bool finished_ = false;
};

}  // namespace movedepth
