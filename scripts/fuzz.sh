#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang, ASan + UBSan) and runs each of them.
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET=60] [TARGET...]
#   FUZZ_RUNS=N     stop each target after N executions instead of (or before) the time limit
#   FUZZ_JOBS=N     targets run side by side (default: nproc)
#   BUILD_DIR=DIR   default build-fuzz
#   FUZZ_MALLOC_CONTEXT=N  allocation stack depth ASan keeps while fuzzing (default 0; see run_one)
# Corpora grow in $BUILD_DIR/corpus/<target> (seeded from tests/fuzz/seeds, the repository's real
# files and ../shared/data where present); crashes land in $BUILD_DIR/findings/<target>. Prints a
# table of executions, executions per second and findings; exits 1 when any target found one.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SECONDS_PER_TARGET=${1:-60}
shift || true
BUILD_DIR=${BUILD_DIR:-build-fuzz}
JOBS=${FUZZ_JOBS:-$(nproc)}
ALL=(checkpoint intrinsics kitti_calibration model_profile oxts pcd ply pth reconstruct_config speed_csv split
  synth_config timestamps train_config trajectory)
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=("${ALL[@]}")

./scripts/install_deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DMOVEDEPTH_FUZZ=ON -DMOVEDEPTH_BUILD_TESTS=OFF -DMOVEDEPTH_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)" --target fuzz_all

FUZZ_BIN=$BUILD_DIR/tests/fuzz
SHARED=$ROOT/../shared
SEP=$'\n==> next file <==\n'
seed_dir() { mkdir -p "$BUILD_DIR/corpus/$1"; echo "$BUILD_DIR/corpus/$1"; }
add_seed() { [ -f "$2" ] && cp -f "$2" "$(seed_dir "$1")/seed_$(basename "$(dirname "$2")")_$(basename "$2")" || true; }
head_seed() { [ -f "$2" ] && head -n "${3:-20}" "$2" >"$(seed_dir "$1")/seed_head_$(basename "$2")" || true; }

for t in "${ALL[@]}"; do
  seed_dir "$t" >/dev/null
  [ -d tests/fuzz/seeds/$t ] && cp -f tests/fuzz/seeds/$t/* "$BUILD_DIR/corpus/$t/"
done
for d in data_samples/sample_drive "$SHARED"/data/kitti_raw/*; do
  [ -f "$d/calib_cam_to_cam.txt" ] || continue
  { cat "$d/calib_cam_to_cam.txt"; printf '%s' "$SEP"; cat "$d/calib_velo_to_cam.txt"; printf '%s' "$SEP"
    cat "$d/calib_imu_to_velo.txt"; } >"$(seed_dir kitti_calibration)/seed_$(basename "$d")"
done
for drive in data_samples/sample_drive/synth_sync "$SHARED"/data/kitti_raw/*/*_sync; do
  [ -d "$drive" ] || continue
  add_seed oxts "$(ls "$drive"/oxts/data/*.txt 2>/dev/null | head -1)"
  head_seed timestamps "$drive/oxts/timestamps.txt"
  head_seed timestamps "$drive/image_02/timestamps.txt"
done
head_seed trajectory data_samples/sample_drive/synth_sync/poses.txt
for f in configs/reconstruct.yaml; do add_seed reconstruct_config "$f"; done
for f in configs/train_*.yaml configs/ablation/train_*.yaml; do add_seed train_config "$f"; done
for f in configs/model_*.yaml configs/ablation/model_*.yaml; do add_seed model_profile "$f"; done
for f in configs/synth_*.yaml; do add_seed synth_config "$f"; done
add_seed pth "$SHARED/fixtures/movedepth_parity/mask_cnn.pth"
[ -f "$BUILD_DIR/corpus/checkpoint/seed_tiny.ckpt" ] && [ "$BUILD_DIR/corpus/checkpoint/seed_tiny.ckpt" -nt tests/fuzz/checkpoint_fuzz.cc ] ||
  MOVEDEPTH_FUZZ_WRITE_SEED="$BUILD_DIR/corpus/checkpoint/seed_tiny.ckpt" "$FUZZ_BIN/checkpoint_fuzz"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$ROOT/tests/fuzz/lsan_fuzz.supp}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
mkdir -p "$BUILD_DIR/logs"
run_one() {
  local t=$1 findings=$BUILD_DIR/findings/$1
  rm -rf "$findings" && mkdir -p "$findings"  # a finding stays until the next run of its target
  local extra=()
  [ -n "${FUZZ_RUNS:-}" ] && extra+=(-runs="$FUZZ_RUNS")
  # The checkpoint seed is a few hundred kB: let its mutants be as long as the seed (libFuzzer
  # would cut every input to 1 MB at most, and a cut zip fails its first check).
  if [ "$t" = checkpoint ]; then
    extra+=(-max_len=$(( $(stat -c %s "$BUILD_DIR/corpus/checkpoint/seed_tiny.ckpt") + 4096 )))
  else
    extra+=(-max_len=65536)
  fi
  # Leak checks after every input make the torch targets ~5x slower: fuzz without them, then
  # replay the whole corpus once with leak detection on. While fuzzing, ASan records no allocation
  # stacks (malloc_context_size=0): with them the YAML targets' stack depot grew with every new
  # nesting depth until a process reached ~1.3 GB and slowed from ~1,000 to ~25 exec/s. A finding's
  # input replayed by hand (or in the leak pass, which keeps the default) gives the full stacks.
  ASAN_OPTIONS="$ASAN_OPTIONS:malloc_context_size=${FUZZ_MALLOC_CONTEXT:-0}" "$FUZZ_BIN/${t}_fuzz" -max_total_time="$SECONDS_PER_TARGET" -timeout=20 -rss_limit_mb=2560 -malloc_limit_mb=1024 \
    -detect_leaks=0 -print_final_stats=1 -artifact_prefix="$findings/" "${extra[@]}" \
    "$BUILD_DIR/corpus/$t" >"$BUILD_DIR/logs/$t.log" 2>&1 || return 1
  "$FUZZ_BIN/${t}_fuzz" -runs=0 -detect_leaks=1 -timeout=60 -rss_limit_mb=2560 -artifact_prefix="$findings/" \
    "$BUILD_DIR/corpus/$t" >"$BUILD_DIR/logs/$t.leaks.log" 2>&1
}
export -f run_one
export BUILD_DIR FUZZ_BIN SECONDS_PER_TARGET FUZZ_RUNS
failed=0
printf '%s\n' "${TARGETS[@]}" | xargs -P "$JOBS" -I{} bash -c 'run_one {} || echo "fuzz: {} stopped with a finding (see $BUILD_DIR/logs/{}.log)" >&2' || true

printf '%-18s %12s %10s %9s %s\n' target executions exec/s corpus findings
for t in "${TARGETS[@]}"; do
  log=$BUILD_DIR/logs/$t.log
  runs=$(awk '/stat::number_of_executed_units:/ {v=$2} END {print v}' "$log")
  eps=$(awk '/stat::average_exec_per_sec:/ {v=$2} END {print v}' "$log")
  n=$(ls "$BUILD_DIR/corpus/$t" | wc -l)
  found=$(ls "$BUILD_DIR/findings/$t" 2>/dev/null | wc -l)
  printf '%-18s %12s %10s %9s %s\n' "$t" "${runs:-?}" "${eps:-?}" "$n" "$found"
  if [ "$found" -ne 0 ] || [ -z "$runs" ]; then failed=1; fi
done
exit $failed
