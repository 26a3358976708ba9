# Issue 14 diagnostic: can the multi-view branch read parallax from its cost volume at all? Only
# the MVS branch and U train (mvs_only: DepthNet and PoseNet frozen, from the supervised PoseNet of
# train_lite_posenet_rot.yaml), with the spec's L_mvs and L_fuse plus a scale-invariant log-depth
# L1 against the synthetic drives' dense ground truth; cost-volume sources t-1..t-4.
# Then: movedepth train --config configs/experiments/train_lite_mvs_gt.yaml   (--resume to continue)
profile: lite
init_weights: runs/train_lite_posenet_rot/model.ckpt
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
batch_size: 4
steps: 800
learning_rate: 2.0e-4
lr_step: 600
lr_gamma: 0.3
seed: 14
threads: 2
velocity_warmup_steps: 0
max_frame_gap: 4
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_mvs_gt
mvs_only: true
mvs_depth_supervision_weight: 1.0
