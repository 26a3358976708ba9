# The shipped sample model: the lite profile on 8 synthetic sequences (seeds 1001-1008; evaluation
# uses 2001-2002 and the sample 7, never trained on). Regenerate the data first:
#   for s in 1001 1002 1003 1004 1005 1006 1007 1008; do
#     movedepth synth --config configs/synth_default.yaml --seed $s --frames 150 --out runs/synth_train/s$s
#   done
# then: movedepth train --config configs/train_lite.yaml   (add --resume to continue)
profile: lite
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
steps: 5000              # 5000 x ~1.2 s/step alone on 2 cores = ~1.7 h
learning_rate: 2.0e-4
lr_step: 4000
lr_gamma: 0.1
seed: 1
threads: 2
velocity_warmup_steps: 1500   # fixed range first, as the authors' epochs 0-8
mask_loss: false
checkpoint_every: 250
log_every: 25
out_dir: runs/train_lite
