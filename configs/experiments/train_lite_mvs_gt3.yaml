# Issue 14, third MVS stage: continues train_lite_mvs_gt2.yaml with cost-volume sources up to
# t-8 (up to twice the parallax of t-4), to see whether the matching share of the MVS gain grows
# (session 13: with a wrong source the fused depth kept about half of its gain over mono).
# Then: movedepth train --config configs/experiments/train_lite_mvs_gt3.yaml   (--resume to continue)
profile: lite
init_weights: runs/train_lite_mvs_gt2/model.ckpt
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
seed: 16
threads: 2
velocity_warmup_steps: 0
max_frame_gap: 8
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_mvs_gt3
mvs_only: true
mvs_depth_supervision_weight: 1.0
