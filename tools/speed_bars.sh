#!/usr/bin/env bash
# The stack's three speed bars, measured side by side in one run, on the fast path and on the stock
# path beside it (issues 31 and 27):
#   1. acorn bench stack     lockstep overhead per step above the bare in-process loop: composed (the
#                            fast path) and a process per node on rclpy's executor (stock), interleaved
#   2. acorn eval            the 2-worker sweep's steps/s (80 compact-ACT NORMAL episodes), --composed
#                            and stock
#   3. acorn bench realtime  missed steps and tick p99 in real time (the sim at SCHED_FIFO 50), on
#                            rclpy's executor (stock, the default) and with ACORN_EXECUTOR=lean
# and, first, what each per-step message costs written and read by rclpy vs the core.
# Usage: tools/speed_bars.sh OUT_DIR [REALTIME_EPISODES]   (from the repository root, after
# make setup, on a quiet machine: every number is wall time). Writes OUT_DIR/{machine,messages,
# stack,sweep,realtime}.txt, each the command's own output under the command line that made it,
# and OUT_DIR/summary.txt, the lines that hold the bars (SUMMARY_ONLY=1: only that, from the
# files already there). About 12 minutes on 2 cores with 20 real-time episodes.
set -euo pipefail
out=${1:?usage: tools/speed_bars.sh OUT_DIR [REALTIME_EPISODES]}
realtime_episodes=${2:-20}
mkdir -p "$out"

summary() {
  cat "$out/machine.txt"
  echo
  echo "-- python -m acorn_ros.bench.messages (us per message; above 1x the core is faster than rclpy)"
  tail -n +2 "$out/messages.txt"
  echo
  echo "-- acorn bench stack (bar: composed <= +1.0 ms per step above the bare loop)"
  grep -E "^(loop|bare|ROS lockstep)" "$out/stack.txt" || true
  echo
  echo "-- acorn eval --composed, 2 workers (bar: >= 300 steps/s)"
  grep -E "throughput:|episodes scored" "$out/sweep.txt" || true
  echo "-- acorn eval, stock path (a process per node on rclpy's executor), 2 workers"
  grep -E "throughput:|episodes scored" "$out/sweep_stock.txt" || true
  echo
  echo "-- acorn bench realtime, stock executor (bars: <= 0.1 % missed, tick p99 <= 22 ms)"
  grep -E "^(mode|lockstep|realtime)" "$out/realtime.txt" || true
  echo "-- acorn bench realtime, ACORN_EXECUTOR=lean"
  grep -E "^(mode|lockstep|realtime)" "$out/realtime_lean.txt" || true
}

if [[ ${SUMMARY_ONLY:-0} == 1 ]]; then
  summary > "$out/summary.txt"
  cat "$out/summary.txt"
  exit 0
fi

eval "$(PYTHONPATH=src .venv/bin/python -m acorn.environment)"
acorn=.venv/bin/acorn
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

run() {  # run NAME COMMAND...: the command line, then its output, into OUT_DIR/NAME.txt
  local name=$1
  shift
  echo "== $name: $*" >&2
  { echo "\$ $*"; "$@" 2>&1; } | tee "$out/$name.txt" >&2
}

{
  echo "commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- src ros_ws || echo ' (with uncommitted changes)')"
  echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
  echo "cpus $(nproc), load before: $(cut -d' ' -f1-3 /proc/loadavg)"
} > "$out/machine.txt"

run messages .venv/bin/python -m acorn_ros.bench.messages --repeat 5000
run stack "$acorn" bench stack --policy checkpoints/act_compact --episodes 3 --seed 1000 --realtime-steps 0
run sweep "$acorn" eval --policy act=checkpoints/act_compact --noise normal --episodes 80 --seed 1000 \
  --workers 2 --out "$scratch/sweep" --no-plots --composed
run sweep_stock "$acorn" eval --policy act=checkpoints/act_compact --noise normal --episodes 80 --seed 1000 \
  --workers 2 --out "$scratch/sweep_stock" --no-plots
run realtime "$acorn" bench realtime --policy checkpoints/act_compact --episodes "$realtime_episodes" --seed 1000 \
  --out "$scratch/realtime"
run realtime_lean env ACORN_EXECUTOR=lean "$acorn" bench realtime --policy checkpoints/act_compact \
  --episodes "$realtime_episodes" --seed 1000 --out "$scratch/realtime_lean"
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$out/machine.txt"

summary > "$out/summary.txt"
cat "$out/summary.txt"
