# Issue 14 experiment: PoseNet alone, supervised by the synthetic drives' ground-truth poses, from
# the first stage (train_lite_gaps.yaml). Each sample is one pair (t-g, t) or (t, t-g), g in 0..4.
# Same data as train_lite_gaps.yaml. Then: movedepth train --config configs/experiments/train_lite_posenet.yaml
profile: lite
init_weights: docs/results/session11/model_lite_gaps_stage1.ckpt  # = runs/train_lite_gaps/model.ckpt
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
steps: 1500
learning_rate: 3.0e-4
lr_step: 1000
lr_gamma: 0.3
seed: 12
threads: 2
pose_only: true
pose_supervision_weight: 1.0
pose_supervision_max_gap: 4
checkpoint_every: 250
log_every: 25
out_dir: runs/train_lite_posenet
