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
  max_depth_m: 40
  max_uncertainty: 0.8  # fuse pixels with U (weight of mono) up to this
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
  enabled: true  # fine-tune the model on this input's frames before reconstructing (--adapt)
  steps: 400  # optimiser steps
  max_minutes: 0  # time budget of the adaptation (0 = none)
  batch_size: 4
  learning_rate: 0.0001
  seed: 1  # data order and augmentation
  velocity_weight: 0.05  # velocity supervision where the speed is known (0 = off)
  velocity_start: 0.25  # fraction of the steps before the velocity term starts
  bf16: false  # bfloat16 autocast of the convolutions in the training steps
  mono_scales: 1  # decoder scales in the monocular loss (training: 4)
  max_frame_gap: 1  # the cost volume's source in training: t-g, g drawn from 1..this
  holdout_every: 8  # every n-th triplet held out to guard the result
  validate_every: 50  # steps between held-out checks
  min_image_change: 0.004  # below: a static video, adaptation skipped
  min_speed_mps: 0.5  # median known speed below: static, skipped
  min_speed_coverage: 0.9  # fraction of frames with speed below: skipped
threads: 2  # CPU threads for the compute stages
