# Issue 14 experiment (session 30): the lite profile with the synthetic world's metres per network
# unit. The shipped DepthNet's depth x 62 is metres on the training drives (median of ground truth /
# prediction: 62.4 on s1001, 61.5 on s1005), so a PoseNet supervised in metres / 62 stays consistent
# with the depth the cost volume is centred on. The lite default, 30, is what the shipped model's
# first stage trained with (its PoseNet x 30 is 0.6 x the true step; it is consistent with the
# depth only through the photometric loss).
base: lite
velocity_ratio: 62.0
