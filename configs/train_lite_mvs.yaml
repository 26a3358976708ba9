# The shipped model's second stage (session 29): the multi-view branch and U trained on the
# synthetic drives' dense depth, DepthNet and PoseNet frozen (mvs_only: the first stage's monocular
# depth and pose, configs/train_lite.yaml, which adapt well to a user's video) -- session 13's
# recipe, there from a retrained PoseNet whose depth adapted worse. Cost-volume source t-1 only:
# the first stage's PoseNet gives wider pairs the one-step translation. 1,500 steps, 515 s here.
# Data: the drives of configs/train_lite.yaml plus two corner drives:
#   movedepth synth --config configs/synth_corner.yaml --seed 3101 --frames 150 --out runs/synth_train/c3101
#   (and 3102). The first stage's weights are the shipped model before session 29:
#   git show 4322b34:data_samples/model_lite.ckpt > runs/train_lite/model_stage1.ckpt
# Then: movedepth train --config configs/train_lite_mvs.yaml   (--resume to continue), and
#   movedepth export-model --in runs/train_lite_mvs/last.ckpt --out data_samples/model_lite.ckpt
profile: lite
init_weights: runs/train_lite/model_stage1.ckpt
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
steps: 1500
learning_rate: 2.0e-4
lr_step: 1100
lr_gamma: 0.3
seed: 29
threads: 2
velocity_warmup_steps: 0
max_frame_gap: 1
mono_loss_scales: 1
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_mvs
mvs_only: true
mvs_depth_supervision_weight: 1.0
