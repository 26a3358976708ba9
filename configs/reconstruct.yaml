# movedepth reconstruct settings. Every key is optional; command-line flags override these.
# Unknown keys are rejected.
input:
  kind: auto            # auto | kitti_raw | kitti_odometry | image_folder | video
  camera: 2             # KITTI camera: raw 2 (left colour) | 3; odometry 0..3
  on_bad_frame: stop    # a frame that cannot be decoded: stop | skip (with a warning)
  first_frame: 0
  max_frames: 0         # 0 = all
scale:
  source: auto          # auto (known speed when the input has it, else camera height) | speed | camera_height
  camera_height_m: 1.65
  static_speed_mps: 0.3
  smoothing_window: 15  # (before the first estimate: the model profile's velocity_ratio m/unit)
  depth_scale: auto     # written depth: auto (camera height where it disagrees with the speed scale) | motion | camera_height
  depth_scale_disagreement: 0.15  # auto: |height scale / motion scale - 1| above this
  speed_csv: ""         # optional speed log: lines "timestamp_s,speed_mps" on the frames' clock
mapping:
  pose_graph: true
  skip_edges: true      # also (t-2, t) edges from the pose network
  voxel_m: 0.10
  min_depth_m: 1.0
  max_depth_m: 20.0     # metres; farther depth is seen again from closer and is the least accurate
  max_uncertainty: 0.8  # fuse pixels with U (weight of mono depth) up to this
  confidence_weighting: true  # weigh each fused pixel by (1 - U) / depth^2 (false: every pixel weighs 1)
  pixel_stride: 2
  outlier_neighbours: 16  # statistical outlier removal, k nearest neighbours (0 = off)
  outlier_std: 2.0        # drop points whose mean neighbour distance > mean + 2 std
  outlier_tile_m: 40.0    # processed in x-z tiles this size: peak memory ~ points of one tile
  # Multi-view consistency before fusion (mapping/consistency.h): a pixel's depth goes into the map
  # only where at least min_views of the frames within `window` on each side reproduce it (round
  # trip through their depth within reprojection_px, depth within depth_error). 0 = off.
  consistency_window: 2
  consistency_min_views: 2
  consistency_reprojection_px: 2.0
  consistency_depth_error: 0.03
odometry:               # pose-graph edge standard deviations (metres, radians); see mapping/odometry.h
  static_sigma_translation_m: 0.002
  static_sigma_rotation_rad: 0.0005
  sigma_translation_base_m: 0.02
  sigma_translation_per_m: 0.1   # sigma_t = base + per_m x step x (uncertainty_offset + mean U)
  uncertainty_offset: 0.5
  sigma_rotation_rad: 0.004
  skip_sigma_translation_base_m: 0.03
  skip_sigma_rotation_rad: 0.006
geometry:               # feature tracks + essential matrix refine PoseNet's poses (mapping/geometric_refinement.h)
  enabled: true
  max_features: 500     # corners per frame, over a grid_cols x grid_rows bucket grid
  grid_cols: 8
  grid_rows: 3
  fb_max_error_px: 1.0  # forward-backward KLT check
  ransac_threshold_px: 1.0
  min_inliers: 30       # fewer: the network's pose for that frame (reason in frames.csv)
  min_parallax_px: 1.0  # below: rotation from a pure-rotation fit, direction from the network
  max_rotation_gap_deg: 5.0   # vs the network, above: rejected as a failed estimate
  max_direction_gap_deg: 45.0
  direction_continuity: true  # ... unless the network's is off the last geometric step's and the geometry's is not
  continuity_frames: 5
  # Where no speed set the step (camera-height scale x PoseNet's translation): its length from the
  # pair's tracks triangulated against the written depth, median factor over +-step_window frames.
  step_from_depth: true
  step_min_parallax_px: 3.0
  step_max_depth_m: 30.0
  step_min_points: 20
  step_window: 7
  step_disagreement: 0.1  # a factor within 10 % of 1 leaves the step as it was
  sigma_rotation_rad: 0.0005  # pose-graph rotation sigma of geometric edges
  image_scale: 1.0      # frames resized by this before tracking
  cost_volume: false    # the multi-view depth again with the geometric pose (the network runs twice)
  # Sliding-window bundle adjustment over the tracks (0 = off). On turning drives it halves the
  # heading and trajectory errors (90-degree corner: heading error 6.0 -> 2.0 deg); on the nearly
  # straight KITTI drive it is slightly worse than the pairwise geometry (t_err 1.12 % vs 0.95 %).
  ba_window: 7
  ba_stride: 2          # a window ends every ba_stride frames
  ba_min_track_length: 3
  ba_huber_px: 1.0
  ba_step_sigma: 0.02   # step-length prior (speed x dt, or the network's metric step), fraction
  ba_max_correction_deg: 2.0  # a window turning a step by more is rejected (pairwise poses stay)
  ba_max_rms_px: 2.0
  # The tracks triangulated for the adaptation's sparse depth (adapt.sparse_depth_weight): seen in
  # at least this many frames, rays at least this far apart, reprojection error and depth limits.
  sparse_min_observations: 3
  sparse_min_angle_deg: 1.0
  sparse_max_error_px: 1.0
  sparse_max_depth_m: 80.0
depth_calibration:      # the written depth corrected by the tracks triangulated with the final poses (core/depth_calibration.h)
  enabled: true         # needs geometry.enabled (skipped without it)
  curve: false          # one curve for the whole video: the tracks' median depth ratio in bins of the predicted depth
  min_points: 500       # fewer usable points: no curve
  points_per_bin: 300   # bins of at least this many points ...
  max_bins: 12          # ... and at most this many
  max_correction: 0.5   # |log factor| of any knot or local ratio at most (x0.61 .. x1.65)
  keep_scale: true      # the correction's median over the points is 1: shape only, the scale stays the odometry's
  local_lambda: 1000    # each frame corrected by its own points, spread edge-aware over its colours (0 = off)
  local_sigma_color: 10 # colour difference (8-bit levels) where the local correction stops
  local_dead_zone: 0.0  # |log ratio| within which a point agrees with the depth
  flow: true            # points from dense optical flow (DIS) to frames t - flow_gap and t + flow_gap join the local correction
  flow_gap: 1
  flow_max_gap: 3       # also the gaps flow_gap + 1 .. flow_max_gap (>= flow_gap), each with its own two sources
  flow_step_px: 4       # one pixel tried every this many in x and y
  flow_min_parallax_px: 3       # pixels between the flow's end and the point at infinity, at least
  flow_max_epipolar_px: 1.0     # the flow's end this close to the epipolar line
  flow_max_forward_backward_px: 1.0
  flow_min_gradient: 4  # image gradient (8-bit levels per pixel) a flow point needs
  flow_max_disagreement: 0.05  # |log| difference of the depths from t - gap and t + gap, at most
  flow_max_log_ratio_to_depth: 0.5  # |log(flow point / depth)|, the video's median ratio divided out, at most
  flow_min_depth_m: 1.0
  flow_max_depth_m: 80.0
network:
  depth_output: fused   # the depth written and mapped: fused (U mono + (1 - U) MVS) | mono (the monocular depth alone)
  flip_average: false   # test-time mirroring: depth from the plain and the mirrored frames blended (network runs twice)
adapt:                  # fine-tune the model on this input first (--adapt; movedepth/net/adaptation.h)
  enabled: false
  steps: 400
  max_minutes: 0        # time budget (0 = none): the first of steps / minutes ends it
  batch_size: 4
  learning_rate: 3.0e-4  # (1e-4 until session 24; with the sparse depth term the synthetic drives prefer 3e-4)
  lr_schedule: constant  # constant | cosine (from learning_rate down to 0 over the steps)
  seed: 1
  velocity_weight: 0.05 # | s |t| - v dt | in metres where the speed is known (OXTS, --speed-csv)
  velocity_start: 0.25  # ... from this fraction of the steps on, s = the model's metres per unit then
  bf16: false           # bfloat16 autocast of the convolutions in the training steps (CPUs with AVX512-BF16)
  mono_scales: 1        # decoder scales in the monocular loss (training: 4; 1 = full resolution only)
  max_frame_gap: 1      # the cost volume's source in training: t-g, g drawn from 1..this (1 = t-1, the spec)
  wide_sources: false   # frames t-2 and t+2 in the monocular loss too (poses composed from one-step pairs)
  flip_prob: 0.0        # left-right flips of the training triplets (training: 0.5; off fits the video itself)
  color_jitter_prob: 0.0  # colour jitter of the training triplets (training: 0.5)
  ema_decay: 0.95       # moving average of the weights per step, scored beside them at each check (0 = off)
  pose_learning_rate_scale: 1.0  # PoseNet's learning rate = learning_rate x this (session 31)
  freeze_pose_batch_norm: false  # true: PoseNet's batch-norm statistics stay the base model's (for pose-supervised PoseNets; session 30)
  smoothness_weight: 1.0e-3  # edge-aware disparity smoothness in the monocular loss (training: 1e-3)
  sparse_depth_weight: 0.1  # > 0: a pre-pass triangulates the feature tracks; they supervise the depth's shape
  sparse_depth_mono: true   # ... of the mono depth too (false: the MVS and fused depths only)
  flow_points_weight: 0.0   # > 0: the pre-pass's optical-flow points (depth_calibration.flow_*) supervise the MVS and fused depths
  geometric_source_pose: false  # the cost volume in training warps with the pre-pass's trajectory (not PoseNet's pose)
  sparse_depth_needs_speed: false  # true: only where the speed is known (without it the camera height sets the scale)
  track_check: true         # the pre-pass's tracks in the held-out frames score the fused depth at each check
  track_tolerance: 0.25     # kept weights: held-out track error at most (1 + this) x the base model's
  select_by: tracks         # tracks | photometric: what picks the kept weights among the checks (tracks: the held-out track error; photometric without points)
  select_average_only: true  # only the moving average's checks are candidates (ema_decay > 0)
  pose_weight: 0.0          # > 0: the pre-pass's trajectory supervises PoseNet (rotation; translation with speed)
  pose_rotation_weight: 10.0  # ... its rotation part (degrees) weighed by this
  pose_translation_weight: 1.0  # ... its translation part (metres; only with speed, from velocity_start)
  pose_max_gap: 4           # ... pairs (t-g, t), g drawn from 1..this
  disparity_linear_above: 0.8  # disparity: the sigmoid up to this, then a straight line (depth below min_depth; 0 = the model's)
  holdout_every: 8      # every 8th triplet held out: the weights with the lowest held-out loss are kept
  validate_every: 50
render:
  depth_video: true
  flythrough: true
  video_height: 192
  flythrough_width: 640
  flythrough_height: 360
  point_size: 2.0
  flythrough_camera: follow   # follow | birdseye | orbit
  flythrough_color: rgb       # rgb | height | depth | uncertainty
threads: 2              # CPU threads for the compute stages
