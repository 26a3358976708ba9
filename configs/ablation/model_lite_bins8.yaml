# The lite profile with 8 depth bins (bins ablation; no tensor shape depends on the bin count).
base: lite
name: lite_bins8
num_bins: 8
