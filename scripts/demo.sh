#!/usr/bin/env bash
# The main job from a fresh clone: install the Debian packages, build movedepth, and reconstruct
# the sample sequence in data_samples/ into out/sample (map, trajectory, videos where built).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
./scripts/install_deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$(nproc)" --target movedepth
"$BUILD_DIR/apps/movedepth" reconstruct --input data_samples/sample_drive/synth_sync \
    --model data_samples/model_lite.ckpt --out out/sample --overwrite "$@"
echo "outputs in out/sample: trajectory_kitti.txt, trajectory_tum.txt, map.ply, map.pcd,"
echo "  videos/depth.mp4, videos/map_flythrough.mp4, depth/, uncertainty/, summary.json, run.log"
