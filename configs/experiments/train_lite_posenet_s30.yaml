# Issue 14 experiment (session 30), step 1 of 3: PoseNet alone (pose_only), supervised by the
# synthetic drives' ground-truth relative poses, pairs 0..4 frames apart in both orders, from the
# model shipped in session 29 (its DepthNet, multi-view branch and U are not trained here).
# Translation in metres / 62 (model_lite_metric.yaml). 3,000 steps at batch 16, 505 s here.
# Step 2: train_lite_posenet_s30_rot.yaml; step 3: train_lite_mvs_s30.yaml. README, session 30.
#   mkdir -p runs/train_lite_posenet30
#   git show 5e20ffc:data_samples/model_lite.ckpt > runs/train_lite_posenet30/init_session29.ckpt
#   movedepth train --config configs/experiments/train_lite_posenet_s30.yaml   (--resume to continue)
profile: configs/experiments/model_lite_metric.yaml
init_weights: runs/train_lite_posenet30/init_session29.ckpt
sequences:
  - runs/synth_train/s1001/synth_sync
  - runs/synth_train/s1002/synth_sync
  - runs/synth_train/s1003/synth_sync
  - runs/synth_train/s1004/synth_sync
  - runs/synth_train/s1005/synth_sync
  - runs/synth_train/s1006/synth_sync
  - runs/synth_train/s1007/synth_sync
  - runs/synth_train/s1008/synth_sync
  - runs/synth_train/c3101/synth_sync
  - runs/synth_train/c3102/synth_sync
batch_size: 16
steps: 3000
learning_rate: 3.0e-4
lr_step: 2000
lr_gamma: 0.3
seed: 30
threads: 2
pose_only: true
pose_supervision_weight: 1.0
pose_supervision_max_gap: 4
pose_supervision_rotation_weight: 1.0
checkpoint_every: 250
log_every: 50
out_dir: runs/train_lite_posenet30
