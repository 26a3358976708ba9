# Issue 14 experiment (session 30), step 3 of 3: the multi-view branch and U again, on the new
# PoseNet's pose: configs/train_lite_mvs.yaml's recipe (dense depth, DepthNet and PoseNet frozen,
# source t-1), 1,000 steps at batch 4 from step 2's model, 311 s here. Not shipped (README).
#   movedepth train --config configs/experiments/train_lite_mvs_s30.yaml   (--resume to continue)
#   movedepth export-model --in runs/train_lite_mvs_s30/last.ckpt --out candidate.ckpt
profile: configs/experiments/model_lite_metric.yaml
init_weights: runs/train_lite_posenet30_rot/model.ckpt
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
seed: 32
threads: 2
velocity_warmup_steps: 0
max_frame_gap: 1
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_mvs_s30
mvs_only: true
mvs_depth_supervision_weight: 1.0
