#!/usr/bin/env bash
# Data-parallel training on this machine: N ranks of `movedepth train`, Gloo over loopback.
# Usage: scripts/train_local_ddp.sh N CONFIG [train flags, e.g. --out runs/ddp --resume]
#   MASTER_PORT (default 29500), THREADS_PER_RANK (--threads of each rank; default cores / N, at
#   least 1), BIN (default
#   build/apps/movedepth). Rank 0 prints progress and writes the checkpoints; ranks 1..N-1 log to
#   <out>/rank<r>.log. If any rank fails, the others stop within --dist-timeout (default 300 s);
#   the script exits with the first non-zero exit code.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 2 ]; then
  echo "usage: $0 N CONFIG [train flags]" >&2
  exit 2
fi
N=$1
CONFIG=$2
shift 2
BIN=${BIN:-build/apps/movedepth}
PORT=${MASTER_PORT:-29500}
[ -x "$BIN" ] || { echo "$0: $BIN not built (cmake --build build)" >&2; exit 1; }
case "$N" in ''|*[!0-9]*) echo "$0: N must be a positive integer, got '$N'" >&2; exit 2;; esac
[ "$N" -ge 1 ] || { echo "$0: N must be >= 1" >&2; exit 2; }
OUT=$(awk '$1 == "out_dir:" {print $2}' "$CONFIG")
for ((i = 1; i <= $#; ++i)); do [ "${!i}" = --out ] && { j=$((i + 1)); OUT=${!j}; }; done
OUT=${OUT:-runs/train}
mkdir -p "$OUT"
THREADS=${THREADS_PER_RANK:-$(( $(nproc) / N > 0 ? $(nproc) / N : 1 ))}
pids=()
for ((r = N - 1; r >= 1; --r)); do
  "$BIN" train --config "$CONFIG" --world-size "$N" --rank "$r" --master "127.0.0.1:$PORT" --threads "$THREADS" --no-progress "$@" \
    >"$OUT/rank$r.log" 2>&1 &
  pids+=($!)
done
rc=0
"$BIN" train --config "$CONFIG" --world-size "$N" --rank 0 --master "127.0.0.1:$PORT" --threads "$THREADS" "$@" || rc=$?
for p in "${pids[@]}"; do
  wait "$p" || { r=$?; [ $rc -eq 0 ] && rc=$r; }
done
exit $rc
