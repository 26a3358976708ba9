# Issue 14 experiment (session 31), step 2 of 2: the multi-view branch and U again on the
# photometrically tied PoseNet of train_lite_posenet_s31_photo.yaml (the recipe of
# train_lite_mvs_s30.yaml: dense depth, DepthNet and PoseNet frozen, source t-1; 1,000 steps at
# batch 4). Not shipped (README, session 31).
#   movedepth train --config configs/experiments/train_lite_mvs_s31.yaml   (--resume to continue)
profile: configs/experiments/model_lite_metric.yaml
init_weights: runs/train_lite_posenet31_photo/model.ckpt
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
out_dir: runs/train_lite_mvs_s31
mvs_only: true
mvs_depth_supervision_weight: 1.0
