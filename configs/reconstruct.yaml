# movedepth reconstruct: settings of the stages in this build. Every key is optional; command-line
# flags override these. Unknown keys are rejected.
input:
  kind: auto            # auto | kitti_raw | kitti_odometry | image_folder | video
  camera: 2             # KITTI camera: raw 2 (left colour) | 3; odometry 0..3
  on_bad_frame: stop    # a frame that cannot be decoded: stop | skip (with a warning)
  first_frame: 0
  max_frames: 0         # 0 = all
threads: 2              # CPU threads for the compute stages
gt_depth: lidar_forward # KITTI velodyne GT depth value: lidar_forward (published Eigen GT) | camera_z
