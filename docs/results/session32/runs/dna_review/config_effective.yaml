input:
  kind: auto  # auto | kitti_raw | kitti_odometry | image_folder | video
  camera: 2  # KITTI camera: raw 2 (left colour) | 3; odometry 0..3
  on_bad_frame: stop  # a frame that cannot be decoded: stop | skip (with a warning)
  first_frame: 0
  max_frames: 0  # 0 = all
scale:
  source: auto  # auto (known speed where a frame has one, else camera height) | speed | camera_height
  camera_height_m: 1.65  # camera above the road, metres
  static_speed_mps: 0.3  # below this the camera counts as static
  smoothing_window: 15  # frames in the scale's running median
  depth_scale: auto  # the written depth's scale: auto (camera height where it disagrees with the speed scale) | motion | camera_height
  depth_scale_disagreement: 0.15  # auto: |height scale / motion scale - 1| above this uses camera height for depth
  speed_csv: ""  # speed log 'timestamp_s,speed_mps' on the frames' clock
mapping:
  pose_graph: true  # smooth the trajectory with the Ceres pose graph
  skip_edges: true  # also (t-2, t) edges from the pose network
  voxel_m: 0.1  # fusion voxel, metres
  min_depth_m: 1
  max_depth_m: 20
  max_uncertainty: 0.8  # fuse pixels with U (weight of mono) up to this
  confidence_weighting: true  # weigh each fused pixel by (1 - U) / depth^2 (false: every pixel weighs 1)
  pixel_stride: 2
  flush_distance_m: 60  # voxels this far from the camera are finished
  outlier_neighbours: 16  # statistical outlier removal, k (0 = off)
  outlier_std: 2  # drop points whose mean distance > mean + this x std
  outlier_tile_m: 40  # outlier removal in x-z tiles of this size
  outlier_margin_m: 2  # neighbours seen beyond a tile's border
  consistency_window: 2  # depth checked against this many frames on each side before fusion (0 = off)
  consistency_min_views: 2  # neighbours that must reproduce a pixel's depth
  consistency_reprojection_px: 2  # round trip through a neighbour's depth comes back within this, pixels
  consistency_depth_error: 0.03  # and its depth within this fraction
odometry:
  static_sigma_translation_m: 0.002
  static_sigma_rotation_rad: 0.0005
  sigma_translation_base_m: 0.02
  sigma_translation_per_m: 0.1  # sigma_t = base + per_m x step x (uncertainty_offset + mean U)
  uncertainty_offset: 0.5
  sigma_rotation_rad: 0.004
  skip_sigma_translation_base_m: 0.03
  skip_sigma_rotation_rad: 0.006
  ground_plane_resize: 0.5  # depth resized by this for the plane fit
  huber_delta: 1  # robust loss, in sigmas
  max_iterations: 100  # pose-graph solver iterations
geometry:
  enabled: true  # feature tracks + essential matrix replace PoseNet's rotation and direction
  cost_volume: false  # the cost volume warps with the geometric pose where the geometry posed a frame (network runs twice)
  max_features: 500  # corners per frame
  grid_cols: 8  # bucketing grid
  grid_rows: 3
  min_corner_distance_px: 8
  corner_quality: 0.005
  klt_window_px: 21
  klt_levels: 3
  fb_max_error_px: 1  # forward-backward tracking check
  ransac_threshold_px: 1  # essential-matrix inlier distance
  min_inliers: 30  # fewer: the network's pose for that frame
  min_parallax_px: 1  # median de-rotated flow below: no baseline
  max_rotation_gap_deg: 5  # vs the network, above: rejected
  max_direction_gap_deg: 45  # vs the network, above: rejected
  direction_continuity: true  # a direction off the network's but on the last geometric step's (the network's off it) is kept
  continuity_frames: 5  # how recent that geometric step must be (frames)
  step_from_depth: true  # where no speed set the step: its length from the tracks triangulated against the written depth
  step_min_parallax_px: 3  # a track's de-rotated flow, at least
  step_max_depth_m: 30  # a track's written depth, at most
  step_min_points: 20  # usable tracks a pair needs for its estimate
  step_window: 7  # frames on either side in the median factor
  step_disagreement: 0.1  # a factor within this of 1 leaves the step as it was (PoseNet and the depth agree)
  sigma_rotation_rad: 0.0005  # pose-graph rotation sigma of geometric edges
  image_scale: 1  # frames resized by this before tracking
  ba_window: 7  # sliding-window bundle adjustment, frames (0 = off)
  ba_stride: 2  # a window ends every this many frames
  ba_min_track_length: 3  # observations in the window to use a track
  ba_huber_px: 1  # robust loss scale of the reprojection error
  ba_step_sigma: 0.02  # step-length prior sigma, fraction of the step
  ba_max_iterations: 10
  ba_max_correction_deg: 2  # a window turning a step more: rejected
  ba_max_rms_px: 2  # a window with a larger final RMS: rejected
  sparse_min_observations: 3  # triangulated tracks for the adaptation's sparse depth: frames a track must be seen in
  sparse_min_angle_deg: 1  # and the widest angle between its rays
  sparse_max_error_px: 1  # and its reprojection error in every frame
  sparse_max_depth_m: 80  # and its depth in every frame
network:
  depth_output: fused  # the depth written and mapped: fused (U mono + (1 - U) MVS) | mono (the monocular depth alone)
  flip_average: false  # test-time mirroring: depth blended from the plain and the mirrored frames (network runs twice)
depth_calibration:
  enabled: true  # the written depth corrected by the tracks triangulated with the final poses (curve and/or local)
  min_points: 500  # fewer usable points: no curve
  points_per_bin: 300  # points per bin of the curve, at least
  max_bins: 12  # bins (knots) of the curve, at most
  max_correction: 0.5  # |log factor| of any knot at most
  keep_scale: true  # the correction's median over the points is 1 (shape only; the scale stays the odometry's)
  curve: false  # the one curve per video (false: the local correction alone)
  local_lambda: 1000  # each frame corrected locally by its own points, spread edge-aware over its colours (0 = off)
  local_sigma_color: 10  # colour difference (8-bit levels) across which the local correction stops
  local_dead_zone: 0  # |log ratio| within which a point agrees with the depth (moved this much toward 0)
  flow: true  # points from dense optical flow to frames t - flow_gap and t + flow_gap join the local correction
  flow_gap: 1  # frames between a frame and its flow sources
  flow_max_gap: 3  # also the gaps flow_gap + 1 .. this, each with its own two sources
  flow_step_px: 4  # one flow point tried every this many pixels
  flow_min_parallax_px: 3  # parallax (pixels from the point at infinity) a flow point needs
  flow_max_epipolar_px: 1  # distance of the flow's end from the epipolar line, at most (pixels)
  flow_max_forward_backward_px: 1  # forward-backward flow disagreement, at most (pixels)
  flow_min_gradient: 4  # image gradient (8-bit levels per pixel) a flow point needs
  flow_max_disagreement: 0.05  # |log| difference of the depths from the two sources, at most (else the point is dropped)
  flow_max_log_ratio_to_depth: 0.5  # |log(flow point / depth)| (the video's median ratio divided out), at most
  flow_min_depth_m: 1  # flow points' depth, at least
  flow_max_depth_m: 80  # flow points' depth, at most
render:
  depth_video: true  # videos/depth.mp4: RGB | depth | U
  flythrough: true  # videos/map_flythrough.mp4
  video_height: 192  # panel height of depth.mp4
  flythrough_width: 640
  flythrough_height: 360
  point_size: 2
  flythrough_camera: follow  # follow | birdseye | orbit
  flythrough_color: rgb  # rgb | height | depth | uncertainty
adapt:
  enabled: false  # fine-tune the model on this input's frames before reconstructing (--adapt)
  steps: 400  # optimiser steps
  max_minutes: 0  # time budget of the adaptation (0 = none)
  batch_size: 4
  learning_rate: 0.0003
  lr_schedule: constant  # learning rate over the steps: constant, or cosine from learning_rate down to 0
  seed: 1  # data order and augmentation
  velocity_weight: 0.05  # velocity supervision where the speed is known (0 = off)
  velocity_start: 0.25  # fraction of the steps before the velocity term starts
  bf16: false  # bfloat16 autocast of the convolutions in the training steps
  mono_scales: 1  # decoder scales in the monocular loss (training: 4)
  pose_weight: 0  # pose supervision by the pre-pass's trajectory (0 = off)
  pose_rotation_weight: 10  # its rotation part (degrees) weighed by this
  pose_translation_weight: 1  # its translation part (metres, where the speed is known) weighed by this
  pose_max_gap: 4  # its pairs (t-g, t), g drawn from 1..this
  disparity_linear_above: 0.8  # disparity activation: the sigmoid up to this value, then a straight line (0 = the model's own)
  wide_sources: false  # frames t-2 and t+2 in the monocular loss too (composed one-step poses)
  wide_sources_below_px: 0  # ... only where the one-step parallax is below this many pixels (0 = every pixel)
  max_frame_gap: 1  # the cost volume's source in training: t-g, g drawn from 1..this
  ema_decay: 0.95  # moving average of the weights per step (0 = off)
  pose_learning_rate_scale: 1  # PoseNet's learning rate = learning_rate x this (0: its weights stay the base's)
  freeze_pose_batch_norm: false  # PoseNet's batch-norm statistics stay the base model's (eval mode; its weights still train)
  smoothness_weight: 0.001  # edge-aware disparity smoothness in the monocular loss (training: 1e-3)
  flip_prob: 0  # left-right flips of the training triplets
  color_jitter_prob: 0  # colour jitter of the training triplets
  sparse_depth_needs_speed: false  # the sparse depth term only where the speed is known (without it the camera height sets the scale)
  sparse_depth_weight: 0.1  # feature tracks triangulated in a pre-pass supervise the depth's shape (0 = off, no pre-pass)
  pre_pass_max_features: 500  # corners per frame of the pre-pass's tracks (0 = geometry.max_features)
  sparse_depth_mono: true  # the sparse depth term on the monocular depth too
  flow_points_weight: 0  # the pre-pass's optical-flow points supervise the MVS and fused depths (0 = off)
  geometric_source_pose: false  # the cost volume in training warps with the pre-pass's trajectory instead of PoseNet's pose
  track_check: true  # the pre-pass's tracks in the held-out frames guard the depth (kept weights within track_tolerance)
  track_tolerance: 0.25  # kept weights: held-out track error at most (1 + this) x the base model's
  select_by: tracks  # kept weights: lowest held-out photometric loss, or lowest held-out track error (track_check)
  select_average_only: true  # kept weights: only the moving average's checks are candidates (ema_decay > 0)
  holdout_every: 8  # every n-th triplet held out to guard the result
  validate_every: 50  # steps between held-out checks
  min_image_change: 0.004  # below: a static video, adaptation skipped
  min_speed_mps: 0.5  # median known speed below: static, skipped
  min_speed_coverage: 0.9  # fraction of frames with speed below: skipped
threads: 2  # CPU threads for the compute stages
