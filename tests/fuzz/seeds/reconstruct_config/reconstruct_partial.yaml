adapt:
  steps: 50
  lr: 1.0e-4
fusion:
  voxel_m: 0.1
