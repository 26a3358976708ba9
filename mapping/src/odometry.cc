#include "movedepth/mapping/odometry.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace movedepth {

const char* ScaleSourcePolicyName(ScaleSourcePolicy p) {
  switch (p) {
    case ScaleSourcePolicy::kAuto: return "auto";
    case ScaleSourcePolicy::kSpeed: return "speed";
    case ScaleSourcePolicy::kCameraHeight: return "camera_height";
  }
  return "?";
}

Result<ScaleSourcePolicy> ParseScaleSourcePolicy(const std::string& name) {
  for (ScaleSourcePolicy p : {ScaleSourcePolicy::kAuto, ScaleSourcePolicy::kSpeed, ScaleSourcePolicy::kCameraHeight}) {
    if (name == ScaleSourcePolicyName(p)) return p;
  }
  return InvalidArgument("unknown scale source '" + name + "' (auto | speed | camera_height)");
}

const char* DepthScalePolicyName(DepthScalePolicy p) {
  switch (p) {
    case DepthScalePolicy::kAuto: return "auto";
    case DepthScalePolicy::kMotion: return "motion";
    case DepthScalePolicy::kCameraHeight: return "camera_height";
  }
  return "?";
}

const char* FrameScaleSourceName(FrameScaleSource s) {
  switch (s) {
    case FrameScaleSource::kSpeed: return "speed";
    case FrameScaleSource::kCameraHeight: return "camera_height";
    case FrameScaleSource::kRunning: return "running";
    case FrameScaleSource::kFallback: return "fallback";
  }
  return "?";
}

Status OdometryOptions::Validate(const std::string& ctx) const {
  auto positive = [&](const char* name, double v) -> Status {
    if (!(v > 0) || !std::isfinite(v)) return InvalidArgument(ctx + "." + name + " = " + std::to_string(v) + " must be > 0");
    return Status::Ok();
  };
  MOVEDEPTH_RETURN_IF_ERROR(positive("camera_height_m", camera_height_m));
  if (!(static_speed_mps >= 0) || !std::isfinite(static_speed_mps)) {
    return InvalidArgument(ctx + ".static_speed_mps must be >= 0");
  }
  if (smoothing_window < 1) return InvalidArgument(ctx + ".smoothing_window must be >= 1");
  MOVEDEPTH_RETURN_IF_ERROR(positive("fallback_metres_per_unit", fallback_metres_per_unit));
  if (!(ground_plane_resize > 0 && ground_plane_resize <= 1)) {
    return InvalidArgument(ctx + ".ground_plane_resize must be in (0, 1]");
  }
  MOVEDEPTH_RETURN_IF_ERROR(positive("static_sigma_translation_m", static_sigma_translation_m));
  MOVEDEPTH_RETURN_IF_ERROR(positive("static_sigma_rotation_rad", static_sigma_rotation_rad));
  MOVEDEPTH_RETURN_IF_ERROR(positive("sigma_translation_base_m", sigma_translation_base_m));
  MOVEDEPTH_RETURN_IF_ERROR(positive("sigma_rotation_rad", sigma_rotation_rad));
  MOVEDEPTH_RETURN_IF_ERROR(positive("skip_sigma_translation_base_m", skip_sigma_translation_base_m));
  MOVEDEPTH_RETURN_IF_ERROR(positive("skip_sigma_rotation_rad", skip_sigma_rotation_rad));
  if (!(depth_scale_disagreement >= 0)) return InvalidArgument(ctx + ".depth_scale_disagreement must be >= 0");
  if (!(sigma_translation_per_m >= 0) || !(uncertainty_offset >= 0)) {
    return InvalidArgument(ctx + ".sigma_translation_per_m and uncertainty_offset must be >= 0");
  }
  if (pose_graph_options.max_iterations < 1) return InvalidArgument(ctx + ".pose_graph_options.max_iterations must be >= 1");
  return Status::Ok();
}

int OdometryResult::static_frames() const {
  return static_cast<int>(std::count_if(track.frames.begin(), track.frames.end(),
                                        [](const OdometryFrameRecord& r) { return r.is_static; }));
}

MetricOdometry::MetricOdometry(const OdometryOptions& o)
    : options_(o), smoother_(o.smoothing_window), height_smoother_(o.smoothing_window) {}

Result<std::unique_ptr<MetricOdometry>> MetricOdometry::Create(const OdometryOptions& o) {
  MOVEDEPTH_RETURN_IF_ERROR(o.Validate());
  return std::unique_ptr<MetricOdometry>(new MetricOdometry(o));
}

void MetricOdometry::AddRefinement(std::unique_ptr<OdometryRefinement> r) { refinements_.push_back(std::move(r)); }

bool MetricOdometry::UsesSpeed(const std::optional<double>& speed) const {
  return options_.scale_source != ScaleSourcePolicy::kCameraHeight && speed.has_value();
}

std::optional<double> MetricOdometry::KnownTranslationM(double t, const std::optional<double>& speed) const {
  if (track_.frames.empty() || !UsesSpeed(speed)) return std::nullopt;
  return *speed * (t - track_.frames.back().timestamp_s);
}

Result<OdometryFrameRecord> MetricOdometry::AddFrame(const OdometryFrame& f, const SkipPoseQuery& skip_pose) {
  if (finished_) return InvalidArgument("odometry: AddFrame after Finish");
  const int n = num_frames();
  const bool has_prev = n > 0;
  const double dt = has_prev ? f.timestamp_s - track_.frames.back().timestamp_s : 0.0;
  if (dt < 0) {
    return InvalidArgument("odometry: frame " + std::to_string(n) + " has timestamp " + std::to_string(f.timestamp_s) +
                           " s, before the previous frame's");
  }
  const bool use_speed = UsesSpeed(f.known_speed_mps) && has_prev;
  const double t_norm = f.cam_prev_from_cam_cur_units.translation().norm();
  // The speed over the interval: the mean of both ends where both are known (exact for a constant
  // acceleration; the end speed alone is 4 % short per step when braking at 9 m/s^2 at 10 Hz).
  double interval_speed = f.known_speed_mps.value_or(0.0);
  if (use_speed && UsesSpeed(track_.frames.back().known_speed_mps)) {
    interval_speed = 0.5 * (*f.known_speed_mps + *track_.frames.back().known_speed_mps);
  }

  // 1-2. This frame's scale estimate and the running scale.
  OdometryFrameRecord rec;
  rec.timestamp_s = f.timestamp_s;
  rec.known_speed_mps = f.known_speed_mps;
  rec.mean_uncertainty = f.mean_uncertainty;
  if (use_speed) rec.scale_estimate = ScaleFromSpeed(interval_speed, dt, t_norm, options_.static_speed_mps);
  // The camera-height estimate of this frame (needed for the motion scale without speed, and for
  // the depth's own scale).
  std::optional<double> height_estimate;
  const bool want_height = !rec.scale_estimate ? options_.scale_source != ScaleSourcePolicy::kSpeed
                                               : options_.depth_scale != DepthScalePolicy::kMotion;
  if (want_height && !f.depth_units.empty()) {
    cv::Mat small;
    cv::resize(f.depth_units, small, cv::Size(), options_.ground_plane_resize, options_.ground_plane_resize,
               cv::INTER_NEAREST);
    Result<GroundPlane> g = FitGroundPlane(small, f.intrinsics.Resized(small.cols, small.rows), options_.ground_plane);
    if (g.ok() && g->height > 0) height_estimate = options_.camera_height_m / g->height;
  }
  if (height_estimate) height_smoother_.Add(*height_estimate);
  if (rec.scale_estimate) {
    rec.scale_source = FrameScaleSource::kSpeed;
    ++speed_estimates_;
  } else if (options_.scale_source != ScaleSourcePolicy::kSpeed && height_estimate) {
    rec.scale_estimate = height_estimate;
    rec.scale_source = FrameScaleSource::kCameraHeight;
    ++height_estimates_;
  }
  if (rec.scale_estimate) {
    smoother_.Add(*rec.scale_estimate);
  } else {
    rec.scale_source = smoother_.count() > 0 ? FrameScaleSource::kRunning : FrameScaleSource::kFallback;
  }
  rec.metres_per_unit = smoother_.Current(options_.fallback_metres_per_unit);
  rec.height_metres_per_unit = height_smoother_.Current(0.0);
  rec.depth_metres_per_unit = rec.metres_per_unit;
  if (rec.height_metres_per_unit > 0 && options_.depth_scale != DepthScalePolicy::kMotion) {
    const double gap = std::abs(rec.height_metres_per_unit / rec.metres_per_unit - 1.0);
    if (options_.depth_scale == DepthScalePolicy::kCameraHeight || gap > options_.depth_scale_disagreement) {
      rec.depth_metres_per_unit = rec.height_metres_per_unit;
      rec.depth_from_height = true;
    }
  }

  // 3-4. Metric motion and the static test.
  Pose3 prev_from_cur = f.cam_prev_from_cam_cur_units;
  if (use_speed && t_norm > 1e-9) {
    prev_from_cur.translation() *= (interval_speed * dt) / t_norm;  // network direction, speed length
  } else {
    prev_from_cur.translation() *= rec.metres_per_unit;
  }
  rec.front_end_speed_mps = dt > 0 ? prev_from_cur.translation().norm() / dt : 0.0;
  // Static: no motion over the interval (a frame that arrives at a stop still moved on the way).
  const double speed_for_static = f.known_speed_mps ? (use_speed ? interval_speed : *f.known_speed_mps)
                                                    : rec.front_end_speed_mps;
  rec.is_static = has_prev && speed_for_static < options_.static_speed_mps;
  if (rec.is_static) {
    prev_from_cur = Pose3::Identity();
    rec.pose_source = "static";
  }
  track_.world_from_cam.push_back(has_prev ? track_.world_from_cam.back() * prev_from_cur : Pose3::Identity());

  // 5. Edges.
  const OdometryOptions& o = options_;
  const double step_m = prev_from_cur.translation().norm();
  const double u_factor = o.uncertainty_offset + f.mean_uncertainty;
  if (has_prev) {
    track_.edges.push_back({n - 1, n, prev_from_cur,
                            rec.is_static ? o.static_sigma_translation_m
                                          : o.sigma_translation_base_m + o.sigma_translation_per_m * step_m * u_factor,
                            rec.is_static ? o.static_sigma_rotation_rad : o.sigma_rotation_rad});
  }
  track_.frames.push_back(rec);
  MOVEDEPTH_CHECK(track_.frames.size() == track_.world_from_cam.size());
  for (auto& r : refinements_) {
    MOVEDEPTH_RETURN_IF_ERROR(r->Observe(n, f, track_).WithContext("odometry refinement " + r->name()));
  }
  if (!rec.is_static && !prev_edge_static_) MOVEDEPTH_RETURN_IF_ERROR(AddSkipEdge(n, step_m, u_factor, skip_pose));
  prev_edge_static_ = rec.is_static || n == 0;
  prev_edge_m_ = step_m;
  return rec;
}

Status MetricOdometry::AddSkipEdge(int n, double step_m, double u_factor, const SkipPoseQuery& skip_pose) {
  const OdometryOptions& o = options_;
  if (!o.skip_edges || !skip_pose || n < 2) return Status::Ok();
  for (const auto& r : refinements_) {
    if (r->ReplacesPose(n) || r->ReplacesPose(n - 1)) return Status::Ok();  // its pose, not the network's
  }
  Result<Pose3> skip = skip_pose();
  if (!skip.ok()) return skip.status().WithContext("odometry: skip edge of frame " + std::to_string(n));
  Pose3 p2_from_cur = *skip;
  const double norm = p2_from_cur.translation().norm();
  if (norm > 1e-9) {
    // Rotation and direction from the pose network on (t-2, t); length the sum of the two metric
    // steps (the network never saw two-frame gaps in training).
    const double len = prev_edge_m_ + step_m;
    p2_from_cur.translation() *= len / norm;
    track_.edges.push_back({n - 2, n, p2_from_cur, o.skip_sigma_translation_base_m + o.sigma_translation_per_m * len * u_factor,
                            o.skip_sigma_rotation_rad});
    ++track_.skip_edges;
  }
  return Status::Ok();
}

Result<OdometryResult> MetricOdometry::Finish() {
  if (finished_) return InvalidArgument("odometry: Finish called twice");
  finished_ = true;
  for (auto& r : refinements_) {
    MOVEDEPTH_RETURN_IF_ERROR(r->Refine(&track_).WithContext("odometry refinement " + r->name()));
    MOVEDEPTH_CHECK_MSG(track_.frames.size() == track_.world_from_cam.size(), "refinement " + r->name() + " broke the track");
  }
  OdometryResult out;
  out.speed_estimates = speed_estimates_;
  out.height_estimates = height_estimates_;
  out.scale_source = speed_estimates_ > 0 ? "speed" : height_estimates_ > 0 ? "camera_height" : "fallback_ratio";
  if (options_.pose_graph && num_frames() > 2) {
    MOVEDEPTH_ASSIGN_OR_RETURN(PoseGraphSummary s,
                               OptimizePoseGraph(track_.world_from_cam, track_.edges, options_.pose_graph_options));
    out.pose_graph = s;
  }
  out.track = std::move(track_);
  return out;
}

}  // namespace movedepth
