# Issue 14 experiment (session 31): PoseNet alone (pose_photometric_only) with the photometric
# loss through the frozen DepthNet's depth, so that its translation comes out in that DepthNet's
# units on each image (what reconstruct's speed scale speed x dt / |t| assumes), beside the pose
# supervision (pairs 0..4 apart, both orders; rotation weighed 5x, translation 0.3x) that keeps
# the gaps and the rotation session 30 taught it. From session 30's candidate (its three configs:
# train_lite_posenet_s30.yaml, train_lite_posenet_s30_rot.yaml, train_lite_mvs_s30.yaml).
#   movedepth train --config configs/experiments/train_lite_posenet_s31_photo.yaml   (--resume to continue)
profile: configs/experiments/model_lite_metric.yaml
init_weights: runs/train_lite_mvs_s30/model.ckpt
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
batch_size: 8
steps: 1500
learning_rate: 1.0e-4
lr_step: 1000
lr_gamma: 0.3
seed: 31
threads: 2
pose_photometric_only: true
mono_loss_scales: 4
pose_supervision_weight: 1.0
pose_supervision_max_gap: 4
pose_supervision_rotation_weight: 5.0
pose_supervision_translation_weight: 0.3
checkpoint_every: 100
log_every: 25
out_dir: runs/train_lite_posenet31_photo
