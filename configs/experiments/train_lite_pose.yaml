# Issue 14 experiment, second stage: 500 steps from the first stage's model (run
# train_lite_gaps.yaml first) with the pose-consistency term on (TrainConfig::pose_consistency_weight:
# the pair (t, t) must give no motion, (t, t-1) the inverse of (t-1, t)). First stage: cost-volume
# source drawn from t-1..t-4 and PoseNet's translation velocity-supervised by the synthetic speed
# (every pair, the source pair included), plus two 90-degree-corner drives for rotation.
# Data (about 2 minutes):
#   for s in 1001 1002 1003 1004 1005 1006 1007 1008; do
#     movedepth synth --config configs/synth_default.yaml --seed $s --frames 150 --out runs/synth_train/s$s
#   done
#   for s in 3101 3102; do
#     movedepth synth --config configs/synth_corner.yaml --seed $s --frames 150 --out runs/synth_train/c$s
#   done
# then: movedepth train --config configs/experiments/train_lite_gaps.yaml, then this file (--resume to continue)
# Held out: seeds 2001, 2002 (default world), 3001 (corners), the sample (seed 7).
profile: lite
init_weights: runs/train_lite_gaps/model.ckpt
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
steps: 500
learning_rate: 1.0e-4
lr_step: 100000
lr_gamma: 0.3
seed: 12
threads: 2
velocity_warmup_steps: 0      # the shipped model is past the fixed-range warm-up
max_frame_gap: 4
velocity_weight: 0.2
pose_consistency_weight: 0.02  # static pair -> no motion, reversed pair -> the inverse (0.2 collapsed)
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 250
log_every: 25
out_dir: runs/train_lite_pose
