# Issue 14 experiment, third stage: the whole network again (spec losses, cost-volume source t-1..t-4,
# velocity supervision) from the supervised PoseNet of train_lite_posenet_rot.yaml, with that pose
# supervision kept on, so that the cost volume and U learn from a pose that follows the images.
# Then: movedepth train --config configs/experiments/train_lite_joint.yaml   (--resume to continue)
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
steps: 1000
learning_rate: 1.0e-4
lr_step: 700
lr_gamma: 0.3
seed: 14
threads: 2
velocity_warmup_steps: 0
max_frame_gap: 4
velocity_weight: 0.2
pose_supervision_weight: 1.0
pose_supervision_max_gap: 4
pose_supervision_rotation_weight: 10.0
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_joint
