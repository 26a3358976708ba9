# The lite profile with 32 depth bins (bins ablation; no tensor shape depends on the bin count).
base: lite
name: lite_bins32
num_bins: 32
