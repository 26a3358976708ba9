# Issue 14 experiment (session 30), step 2 of 3: train_lite_posenet_s30.yaml continued with pairs
# up to 8 frames apart and the rotation weighed 10x (session 12's recipe). 1,500 steps, 272 s here.
# (Rotation weighed 20x from the start, pairs to 8, did not learn in 1,100 steps: stopped.)
#   movedepth train --config configs/experiments/train_lite_posenet_s30_rot.yaml
profile: configs/experiments/model_lite_metric.yaml
init_weights: runs/train_lite_posenet30/model.ckpt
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
learning_rate: 1.0e-4
lr_step: 1000
lr_gamma: 0.3
seed: 31
threads: 2
pose_only: true
pose_supervision_weight: 1.0
pose_supervision_max_gap: 8
pose_supervision_rotation_weight: 10.0
checkpoint_every: 250
log_every: 50
out_dir: runs/train_lite_posenet30_rot
