# Issue 14, second MVS stage: continues train_lite_mvs_gt.yaml (MVS branch and U only, dense
# synthetic depth), now with the same ground-truth term on the fused depth, which teaches U to
# choose between mono and MVS (the first stage left U at 0.998: fused = mono).
# Then: movedepth train --config configs/experiments/train_lite_mvs_gt2.yaml   (--resume to continue)
profile: lite
init_weights: runs/train_lite_mvs_gt/model.ckpt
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
steps: 1200
learning_rate: 1.0e-4
lr_step: 900
lr_gamma: 0.3
seed: 15
threads: 2
velocity_warmup_steps: 0
max_frame_gap: 4
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_mvs_gt2
mvs_only: true
mvs_depth_supervision_weight: 1.0
