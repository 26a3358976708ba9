# A 90-degree corner benchmark (README "Geometric pose refinement"): steady 10 m/s in the right lane,
# every curve of the road turns by exactly 90 degrees. Generate 300 frames (30 s, ~300 m):
#   movedepth synth --config configs/synth_corner.yaml --seed 3001 --frames 300 --out DIR
camera:
  width: 640
  height: 192
speed_profile:
  - {speed_mps: 10.0, ramp_s: 0.0, hold_s: 60.0}
world:
  moving_cars: 6
  curve_min_deg: 90
  curve_max_deg: 90
