# The committed sample in data_samples/ (36 frames): cruising, braking to a stop, standing still,
# pulling away. Regenerate: movedepth synth --config configs/synth_sample.yaml --seed 7 \
#   --frames 36 --out data_samples/sample_drive --overwrite
camera:
  width: 640
  height: 192
speed_profile:
  - {speed_mps: 11.0, ramp_s: 0.0, hold_s: 1.2}
  - {speed_mps: 0.0, ramp_s: 1.2, hold_s: 0.8}
  - {speed_mps: 6.0, ramp_s: 1.4, hold_s: 2.0}
world:
  moving_cars: 8
