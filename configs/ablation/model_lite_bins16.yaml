# The lite profile with 16 depth bins (bins ablation; no tensor shape depends on the bin count).
base: lite
name: lite_bins16
num_bins: 16
