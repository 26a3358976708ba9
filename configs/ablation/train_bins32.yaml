# Bins ablation, 32 bins: fine-tuned 400 steps from the shipped 16-bin model at its final
# learning rate (2e-5), on the training seeds of configs/train_lite.yaml. A short fine-tune, not a
# training from scratch (that is 2-3 h per setting on 2 cores). 16 bins is the control: the same
# 400 steps. Run: movedepth train --config configs/ablation/train_bins32.yaml
profile: configs/ablation/model_lite_bins32.yaml
init_weights: data_samples/model_lite.ckpt
sequences:
  - runs/synth_train/s1001/synth_sync
  - runs/synth_train/s1002/synth_sync
  - runs/synth_train/s1003/synth_sync
  - runs/synth_train/s1004/synth_sync
  - runs/synth_train/s1005/synth_sync
  - runs/synth_train/s1006/synth_sync
  - runs/synth_train/s1007/synth_sync
  - runs/synth_train/s1008/synth_sync
batch_size: 4
steps: 400
learning_rate: 2.0e-5
lr_step: 100000
seed: 2
threads: 2
velocity_warmup_steps: 0
mask_loss: false
checkpoint_every: 100
log_every: 25
out_dir: runs/ablation_bins32
