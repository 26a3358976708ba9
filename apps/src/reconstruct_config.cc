#include "movedepth/apps/reconstruct_config.h"

namespace movedepth {

void BindReconstructConfig(ReconstructConfig* c, OptionTable* t) {
  InputConfig& in = c->input;
  t->AddEnum("input.kind", &in.kind,
             {{"auto", SourceKind::kAuto}, {"kitti_raw", SourceKind::kKittiRaw},
              {"kitti_odometry", SourceKind::kKittiOdometry}, {"image_folder", SourceKind::kImageFolder},
              {"video", SourceKind::kVideo}},
             "auto | kitti_raw | kitti_odometry | image_folder | video");
  t->AddInt("input.camera", &in.camera, 0, 3, "KITTI camera: raw 2 (left colour) | 3; odometry 0..3");
  t->AddEnum("input.on_bad_frame", &in.on_bad_frame, {{"stop", BadFramePolicy::kStop}, {"skip", BadFramePolicy::kSkip}},
             "a frame that cannot be decoded: stop | skip (with a warning)");
  t->AddInt("input.first_frame", &in.first_frame, 0, 100000000);
  t->AddInt("input.max_frames", &in.max_frames, 0, 100000000, "0 = all");

  OdometryOptions& od = c->odometry;
  t->AddEnum("scale.source", &od.scale_source,
             {{"auto", ScaleSourcePolicy::kAuto}, {"speed", ScaleSourcePolicy::kSpeed},
              {"camera_height", ScaleSourcePolicy::kCameraHeight}},
             "auto (known speed where a frame has one, else camera height) | speed | camera_height");
  t->AddDouble("scale.camera_height_m", &od.camera_height_m, 0.1, 10, "camera above the road, metres");
  t->AddDouble("scale.static_speed_mps", &od.static_speed_mps, 0, 5, "below this the camera counts as static");
  t->AddInt("scale.smoothing_window", &od.smoothing_window, 1, 1000, "frames in the scale's running median");
  t->AddEnum("scale.depth_scale", &od.depth_scale,
             {{"auto", DepthScalePolicy::kAuto}, {"motion", DepthScalePolicy::kMotion},
              {"camera_height", DepthScalePolicy::kCameraHeight}},
             "the written depth's scale: auto (camera height where it disagrees with the speed scale) | motion | camera_height");
  t->AddDouble("scale.depth_scale_disagreement", &od.depth_scale_disagreement, 0, 10,
               "auto: |height scale / motion scale - 1| above this uses camera height for depth");
  t->AddRemoved("scale.fallback_ratio",
                "the metres per network unit before the first estimate is the model profile's velocity_ratio");
  t->AddString("scale.speed_csv", &c->speed_csv, {}, "speed log 'timestamp_s,speed_mps' on the frames' clock");

  t->AddBool("mapping.pose_graph", &od.pose_graph, "smooth the trajectory with the Ceres pose graph");
  t->AddBool("mapping.skip_edges", &od.skip_edges, "also (t-2, t) edges from the pose network");
  FusionOptions& fu = c->fusion;
  t->AddDouble("mapping.voxel_m", &fu.voxel_m, 0.005, 10, "fusion voxel, metres");
  t->AddDouble("mapping.min_depth_m", &fu.min_depth_m, 0, 1000);
  t->AddDouble("mapping.max_depth_m", &fu.max_depth_m, 0.1, 1000);
  t->AddDouble("mapping.max_uncertainty", &fu.max_uncertainty, 0, 1, "fuse pixels with U (weight of mono) up to this");
  t->AddBool("mapping.confidence_weighting", &fu.confidence_weighting,
             "weigh each fused pixel by (1 - U) / depth^2 (false: every pixel weighs 1)");
  t->AddInt("mapping.pixel_stride", &fu.pixel_stride, 1, 64);
  t->AddDouble("mapping.flush_distance_m", &fu.flush_distance_m, 1, 100000, "voxels this far from the camera are finished");
  t->AddInt("mapping.outlier_neighbours", &fu.outlier_neighbours, 0, 256, "statistical outlier removal, k (0 = off)");
  t->AddDouble("mapping.outlier_std", &fu.outlier_std, 0.1, 100, "drop points whose mean distance > mean + this x std");
  t->AddDouble("mapping.outlier_tile_m", &fu.outlier_tile_m, 5, 10000, "outlier removal in x-z tiles of this size");
  t->AddDouble("mapping.outlier_margin_m", &fu.outlier_margin_m, 0, 10000, "neighbours seen beyond a tile's border");
  ConsistencyOptions& co = c->consistency;
  t->AddInt("mapping.consistency_window", &co.window, 0, 16,
            "depth checked against this many frames on each side before fusion (0 = off)");
  t->AddInt("mapping.consistency_min_views", &co.min_views, 1, 32, "neighbours that must reproduce a pixel's depth");
  t->AddDouble("mapping.consistency_reprojection_px", &co.max_reprojection_px, 1e-3, 100,
               "round trip through a neighbour's depth comes back within this, pixels");
  t->AddDouble("mapping.consistency_depth_error", &co.max_relative_depth_error, 1e-4, 1,
               "and its depth within this fraction");

  t->AddDouble("odometry.static_sigma_translation_m", &od.static_sigma_translation_m, 1e-6, 100);
  t->AddDouble("odometry.static_sigma_rotation_rad", &od.static_sigma_rotation_rad, 1e-8, 10);
  t->AddDouble("odometry.sigma_translation_base_m", &od.sigma_translation_base_m, 1e-6, 100);
  t->AddDouble("odometry.sigma_translation_per_m", &od.sigma_translation_per_m, 0, 100,
               "sigma_t = base + per_m x step x (uncertainty_offset + mean U)");
  t->AddDouble("odometry.uncertainty_offset", &od.uncertainty_offset, 0, 100);
  t->AddDouble("odometry.sigma_rotation_rad", &od.sigma_rotation_rad, 1e-8, 10);
  t->AddDouble("odometry.skip_sigma_translation_base_m", &od.skip_sigma_translation_base_m, 1e-6, 100);
  t->AddDouble("odometry.skip_sigma_rotation_rad", &od.skip_sigma_rotation_rad, 1e-8, 10);
  t->AddDouble("odometry.ground_plane_resize", &od.ground_plane_resize, 0.05, 1, "depth resized by this for the plane fit");
  t->AddDouble("odometry.huber_delta", &od.pose_graph_options.huber_delta, 1e-3, 1e3, "robust loss, in sigmas");
  t->AddInt("odometry.max_iterations", &od.pose_graph_options.max_iterations, 1, 100000, "pose-graph solver iterations");

  GeometricRefinementOptions& g = c->geometry_options;
  t->AddBool("geometry.enabled", &c->geometry, "feature tracks + essential matrix replace PoseNet's rotation and direction");
  t->AddBool("geometry.cost_volume", &c->geometry_cost_volume,
             "the cost volume warps with the geometric pose where the geometry posed a frame (network runs twice)");
  t->AddInt("geometry.max_features", &g.max_features, 8, 100000, "corners per frame");
  t->AddInt("geometry.grid_cols", &g.grid_cols, 1, 64, "bucketing grid");
  t->AddInt("geometry.grid_rows", &g.grid_rows, 1, 64);
  t->AddDouble("geometry.min_corner_distance_px", &g.min_corner_distance_px, 0.5, 1000);
  t->AddDouble("geometry.corner_quality", &g.corner_quality, 1e-6, 0.999);
  t->AddInt("geometry.klt_window_px", &g.klt_window_px, 5, 201);
  t->AddInt("geometry.klt_levels", &g.klt_levels, 0, 8);
  t->AddDouble("geometry.fb_max_error_px", &g.fb_max_error_px, 1e-3, 100, "forward-backward tracking check");
  t->AddDouble("geometry.ransac_threshold_px", &g.ransac_threshold_px, 1e-3, 100, "essential-matrix inlier distance");
  t->AddInt("geometry.min_inliers", &g.min_inliers, 8, 100000, "fewer: the network's pose for that frame");
  t->AddDouble("geometry.min_parallax_px", &g.min_parallax_px, 0, 1000, "median de-rotated flow below: no baseline");
  t->AddDouble("geometry.max_rotation_gap_deg", &g.max_rotation_gap_deg, 1e-3, 180, "vs the network, above: rejected");
  t->AddDouble("geometry.max_direction_gap_deg", &g.max_direction_gap_deg, 1e-3, 180, "vs the network, above: rejected");
  t->AddBool("geometry.direction_continuity", &g.direction_continuity,
             "a direction off the network's but on the last geometric step's (the network's off it) is kept");
  t->AddInt("geometry.continuity_frames", &g.continuity_frames, 1, 1000,
            "how recent that geometric step must be (frames)");
  t->AddBool("geometry.step_from_depth", &g.step_from_depth,
             "where no speed set the step: its length from the tracks triangulated against the written depth");
  t->AddDouble("geometry.step_min_parallax_px", &g.step_min_parallax_px, 0, 1000, "a track's de-rotated flow, at least");
  t->AddDouble("geometry.step_max_depth_m", &g.step_max_depth_m, 1.01, 1000, "a track's written depth, at most");
  t->AddInt("geometry.step_min_points", &g.step_min_points, 1, 100000, "usable tracks a pair needs for its estimate");
  t->AddInt("geometry.step_window", &g.step_window, 0, 1000, "frames on either side in the median factor");
  t->AddDouble("geometry.step_disagreement", &g.step_disagreement, 0, 0.99,
               "a factor within this of 1 leaves the step as it was (PoseNet and the depth agree)");
  t->AddDouble("geometry.sigma_rotation_rad", &g.sigma_rotation_rad, 1e-8, 10, "pose-graph rotation sigma of geometric edges");
  t->AddDouble("geometry.image_scale", &g.image_scale, 0.11, 1, "frames resized by this before tracking");
  t->AddInt("geometry.ba_window", &g.ba_window, 0, 100, "sliding-window bundle adjustment, frames (0 = off)");
  t->AddInt("geometry.ba_stride", &g.ba_stride, 1, 100, "a window ends every this many frames");
  t->AddInt("geometry.ba_min_track_length", &g.ba_min_track_length, 2, 100, "observations in the window to use a track");
  t->AddDouble("geometry.ba_huber_px", &g.ba_huber_px, 1e-3, 100, "robust loss scale of the reprojection error");
  t->AddDouble("geometry.ba_step_sigma", &g.ba_step_sigma, 1e-4, 10, "step-length prior sigma, fraction of the step");
  t->AddInt("geometry.ba_max_iterations", &g.ba_max_iterations, 1, 1000);
  t->AddDouble("geometry.ba_max_correction_deg", &g.ba_max_correction_deg, 1e-3, 180, "a window turning a step more: rejected");
  t->AddDouble("geometry.ba_max_rms_px", &g.ba_max_rms_px, 1e-3, 100, "a window with a larger final RMS: rejected");

  SparseDepthOptions& sd = c->sparse_depth_options;
  t->AddInt("geometry.sparse_min_observations", &sd.min_observations, 2, 1000,
            "triangulated tracks for the adaptation's sparse depth: frames a track must be seen in");
  t->AddDouble("geometry.sparse_min_angle_deg", &sd.min_angle_deg, 1e-3, 44, "and the widest angle between its rays");
  t->AddDouble("geometry.sparse_max_error_px", &sd.max_error_px, 1e-3, 100,
               "and its reprojection error in every frame");
  t->AddDouble("geometry.sparse_max_depth_m", &sd.max_depth_m, 1.5, 10000, "and its depth in every frame");

  t->AddEnum("network.depth_output", &c->depth_output,
             {{"fused", DepthOutput::kFused}, {"mono", DepthOutput::kMono}},
             "the depth written and mapped: fused (U mono + (1 - U) MVS) | mono (the monocular depth alone)");
  t->AddBool("network.flip_average", &c->flip_average,
             "test-time mirroring: depth blended from the plain and the mirrored frames (network runs twice)");

  DepthCalibrationOptions& dc = c->depth_calibration;
  t->AddBool("depth_calibration.enabled", &dc.enabled,
             "the written depth corrected by the tracks triangulated with the final poses (curve and/or local)");
  t->AddInt("depth_calibration.min_points", &dc.min_points, 1, 100000000, "fewer usable points: no curve");
  t->AddInt("depth_calibration.points_per_bin", &dc.points_per_bin, 1, 100000000, "points per bin of the curve, at least");
  t->AddInt("depth_calibration.max_bins", &dc.max_bins, 1, 1000, "bins (knots) of the curve, at most");
  t->AddDouble("depth_calibration.max_correction", &dc.max_correction, 1e-6, 2, "|log factor| of any knot at most");
  t->AddBool("depth_calibration.keep_scale", &dc.keep_scale,
             "the correction's median over the points is 1 (shape only; the scale stays the odometry's)");
  t->AddBool("depth_calibration.curve", &dc.curve, "the one curve per video (false: the local correction alone)");
  t->AddDouble("depth_calibration.local_lambda", &dc.local_lambda, 0, 1e6,
               "each frame corrected locally by its own points, spread edge-aware over its colours (0 = off)");
  t->AddDouble("depth_calibration.local_sigma_color", &dc.local_sigma_color, 1e-6, 255,
               "colour difference (8-bit levels) across which the local correction stops");
  t->AddDouble("depth_calibration.local_dead_zone", &dc.local_dead_zone, 0, 1,
               "|log ratio| within which a point agrees with the depth (moved this much toward 0)");
  FlowDepthOptions& fd = c->flow_depth;
  t->AddBool("depth_calibration.flow", &fd.enabled,
             "points from dense optical flow to frames t - flow_gap and t + flow_gap join the local correction");
  t->AddInt("depth_calibration.flow_gap", &fd.gap, 1, 1000, "frames between a frame and its flow sources");
  t->AddInt("depth_calibration.flow_max_gap", &fd.max_gap, 1, 1000,
            "also the gaps flow_gap + 1 .. this, each with its own two sources");
  t->AddInt("depth_calibration.flow_step_px", &fd.step_px, 1, 1000, "one flow point tried every this many pixels");
  t->AddDouble("depth_calibration.flow_min_parallax_px", &fd.min_parallax_px, 1e-3, 1e4,
               "parallax (pixels from the point at infinity) a flow point needs");
  t->AddDouble("depth_calibration.flow_max_epipolar_px", &fd.max_epipolar_px, 1e-3, 1e3,
               "distance of the flow's end from the epipolar line, at most (pixels)");
  t->AddDouble("depth_calibration.flow_max_forward_backward_px", &fd.max_forward_backward_px, 1e-3, 1e3,
               "forward-backward flow disagreement, at most (pixels)");
  t->AddDouble("depth_calibration.flow_min_gradient", &fd.min_gradient, 0, 1e4,
               "image gradient (8-bit levels per pixel) a flow point needs");
  t->AddDouble("depth_calibration.flow_max_disagreement", &fd.max_disagreement, 1e-6, 10,
               "|log| difference of the depths from the two sources, at most (else the point is dropped)");
  t->AddDouble("depth_calibration.flow_max_log_ratio_to_depth", &fd.max_log_ratio_to_depth, 1e-6, 10,
               "|log(flow point / depth)| (the video's median ratio divided out), at most");
  t->AddDouble("depth_calibration.flow_min_depth_m", &fd.min_depth_m, 1e-3, 1e5, "flow points' depth, at least");
  t->AddDouble("depth_calibration.flow_max_depth_m", &fd.max_depth_m, 1e-3, 1e5, "flow points' depth, at most");

  RenderConfig& r = c->render;
  t->AddBool("render.depth_video", &r.depth_video, "videos/depth.mp4: RGB | depth | U");
  t->AddBool("render.flythrough", &r.flythrough, "videos/map_flythrough.mp4");
  t->AddInt("render.video_height", &r.video_height, 32, 4096, "panel height of depth.mp4");
  t->AddInt("render.flythrough_width", &r.flythrough_video.width, 32, 8192);
  t->AddInt("render.flythrough_height", &r.flythrough_video.height, 32, 8192);
  t->AddDouble("render.point_size", &r.flythrough_video.point_size, 0.5, 64);
  t->AddEnum("render.flythrough_camera", &r.flythrough_video.camera,
             {{"follow", MapCamera::kFollow}, {"birdseye", MapCamera::kBirdseye}, {"orbit", MapCamera::kOrbit}},
             "follow | birdseye | orbit");
  t->AddEnum("render.flythrough_color", &r.flythrough_video.color,
             {{"rgb", MapColor::kRgb}, {"height", MapColor::kHeight}, {"depth", MapColor::kDepth},
              {"uncertainty", MapColor::kUncertainty}},
             "rgb | height | depth | uncertainty");

  AdaptOptions& a = c->adapt_options;
  t->AddBool("adapt.enabled", &c->adapt, "fine-tune the model on this input's frames before reconstructing (--adapt)");
  t->AddInt("adapt.steps", &a.steps, 1, 10000000, "optimiser steps");
  t->AddDouble("adapt.max_minutes", &a.max_minutes, 0, 1e6, "time budget of the adaptation (0 = none)");
  t->AddInt("adapt.batch_size", &a.batch_size, 1, 256);
  t->AddDouble("adapt.learning_rate", &a.learning_rate, 1e-9, 1);
  t->AddEnum("adapt.lr_schedule", &a.lr_schedule,
             {{"constant", AdaptSchedule::kConstant}, {"cosine", AdaptSchedule::kCosine}},
             "learning rate over the steps: constant, or cosine from learning_rate down to 0");
  t->AddInt("adapt.seed", &a.seed, 0, 2000000000, "data order and augmentation");
  t->AddDouble("adapt.velocity_weight", &a.velocity_weight, 0, 100, "velocity supervision where the speed is known (0 = off)");
  t->AddDouble("adapt.velocity_start", &a.velocity_start, 0, 1, "fraction of the steps before the velocity term starts");
  t->AddBool("adapt.bf16", &a.bf16, "bfloat16 autocast of the convolutions in the training steps");
  t->AddInt("adapt.mono_scales", &a.mono_scales, 1, 4, "decoder scales in the monocular loss (training: 4)");
  t->AddDouble("adapt.pose_weight", &a.pose_weight, 0, 100, "pose supervision by the pre-pass's trajectory (0 = off)");
  t->AddDouble("adapt.pose_rotation_weight", &a.pose_rotation_weight, 0, 1000, "its rotation part (degrees) weighed by this");
  t->AddDouble("adapt.pose_translation_weight", &a.pose_translation_weight, 0, 1000,
               "its translation part (metres, where the speed is known) weighed by this");
  t->AddInt("adapt.pose_max_gap", &a.pose_max_gap, 1, 100, "its pairs (t-g, t), g drawn from 1..this");
  t->AddDouble("adapt.disparity_linear_above", &a.disparity_linear_above, 0, 0.999,
               "disparity activation: the sigmoid up to this value, then a straight line (0 = the model's own)");
  t->AddBool("adapt.wide_sources", &a.wide_sources, "frames t-2 and t+2 in the monocular loss too (composed one-step poses)");
  t->AddDouble("adapt.wide_sources_below_px", &a.wide_sources_below_px, 0, 1000,
               "... only where the one-step parallax is below this many pixels (0 = every pixel)");
  t->AddInt("adapt.max_frame_gap", &a.max_frame_gap, 1, 100, "the cost volume's source in training: t-g, g drawn from 1..this");
  t->AddDouble("adapt.ema_decay", &a.ema_decay, 0, 0.999999, "moving average of the weights per step (0 = off)");
  t->AddDouble("adapt.pose_learning_rate_scale", &a.pose_learning_rate_scale, 0, 100,
               "PoseNet's learning rate = learning_rate x this (0: its weights stay the base's)");
  t->AddBool("adapt.freeze_pose_batch_norm", &a.freeze_pose_batch_norm,
             "PoseNet's batch-norm statistics stay the base model's (eval mode; its weights still train)");
  t->AddDouble("adapt.smoothness_weight", &a.smoothness_weight, 0, 10,
               "edge-aware disparity smoothness in the monocular loss (training: 1e-3)");
  t->AddDouble("adapt.flip_prob", &a.flip_prob, 0, 1, "left-right flips of the training triplets");
  t->AddDouble("adapt.color_jitter_prob", &a.color_jitter_prob, 0, 1, "colour jitter of the training triplets");
  t->AddBool("adapt.sparse_depth_needs_speed", &a.sparse_depth_needs_speed,
             "the sparse depth term only where the speed is known (without it the camera height sets the scale)");
  t->AddDouble("adapt.sparse_depth_weight", &a.sparse_depth_weight, 0, 100,
               "feature tracks triangulated in a pre-pass supervise the depth's shape (0 = off, no pre-pass)");
  t->AddInt("adapt.pre_pass_max_features", &a.pre_pass_max_features, 0, 100000,
            "corners per frame of the pre-pass's tracks (0 = geometry.max_features)");
  t->AddBool("adapt.sparse_depth_mono", &a.sparse_depth_mono, "the sparse depth term on the monocular depth too");
  t->AddDouble("adapt.flow_points_weight", &a.flow_points_weight, 0, 100,
               "the pre-pass's optical-flow points supervise the MVS and fused depths (0 = off)");
  t->AddBool("adapt.geometric_source_pose", &a.geometric_source_pose,
             "the cost volume in training warps with the pre-pass's trajectory instead of PoseNet's pose");
  t->AddBool("adapt.track_check", &a.track_check,
             "the pre-pass's tracks in the held-out frames guard the depth (kept weights within track_tolerance)");
  t->AddDouble("adapt.track_tolerance", &a.track_tolerance, 0, 10,
               "kept weights: held-out track error at most (1 + this) x the base model's");
  t->AddEnum("adapt.select_by", &a.select_by,
             {{"photometric", AdaptSelection::kPhotometric}, {"tracks", AdaptSelection::kTracks}},
             "kept weights: lowest held-out photometric loss, or lowest held-out track error (track_check)");
  t->AddBool("adapt.select_average_only", &a.select_average_only,
             "kept weights: only the moving average's checks are candidates (ema_decay > 0)");
  t->AddInt("adapt.holdout_every", &a.holdout_every, 2, 1000, "every n-th triplet held out to guard the result");
  t->AddInt("adapt.validate_every", &a.validate_every, 1, 10000000, "steps between held-out checks");
  t->AddDouble("adapt.min_image_change", &a.min_image_change, 0, 1, "below: a static video, adaptation skipped");
  t->AddDouble("adapt.min_speed_mps", &a.min_speed_mps, 0, 100, "median known speed below: static, skipped");
  t->AddDouble("adapt.min_speed_coverage", &a.min_speed_coverage, 0, 1, "fraction of frames with speed below: skipped");

  t->AddInt("threads", &c->threads, 1, 1024, "CPU threads for the compute stages");
  t->AddRemoved("gt_depth", "reconstruct never used it; `movedepth eval --convention` chooses the GT depth convention");
}

Status ValidateReconstructConfig(const ReconstructConfig& c, const std::string& source) {
  FusionOptions fo = c.fusion;
  fo.threads = c.threads;
  Status s = ValidateFusionOptions(fo);
  if (!s.ok()) return s.WithContext(source + ": mapping");
  s = ValidateConsistencyOptions(c.consistency);
  if (!s.ok()) return s.WithContext(source);
  MOVEDEPTH_RETURN_IF_ERROR(c.odometry.Validate(source + ": odometry"));
  MOVEDEPTH_RETURN_IF_ERROR(c.geometry_options.Validate(source + ": geometry"));
  MOVEDEPTH_RETURN_IF_ERROR(c.sparse_depth_options.Validate(source + ": geometry"));
  MOVEDEPTH_RETURN_IF_ERROR(c.adapt_options.Validate(source + ": adapt"));
  MOVEDEPTH_RETURN_IF_ERROR(c.depth_calibration.Validate(source + ": depth_calibration"));
  MOVEDEPTH_RETURN_IF_ERROR(c.flow_depth.Validate(source + ": depth_calibration"));
  s = ValidateMapVideoOptions(c.render.flythrough_video);
  if (!s.ok()) return s.WithContext(source + ": render");
  return Status::Ok();
}

Result<ReconstructConfig> LoadReconstructConfig(const std::string& path, const std::vector<ConfigOverride>& overrides) {
  ReconstructConfig c;
  OptionTable table;
  BindReconstructConfig(&c, &table);
  if (!path.empty()) MOVEDEPTH_RETURN_IF_ERROR(table.LoadFile(path));
  for (const ConfigOverride& o : overrides) MOVEDEPTH_RETURN_IF_ERROR(table.Set(o.key, o.value, o.source));
  MOVEDEPTH_RETURN_IF_ERROR(ValidateReconstructConfig(c, path.empty() ? "reconstruct settings" : path));
  return c;
}

std::string ReconstructConfigToYaml(const ReconstructConfig& config) {
  ReconstructConfig copy = config;
  OptionTable table;
  BindReconstructConfig(&copy, &table);
  return table.ToYaml();
}

}  // namespace movedepth
