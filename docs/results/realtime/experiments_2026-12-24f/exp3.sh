#!/bin/bash
# exp3.sh NAME WORKTREE SECONDS: acorn bench realtime --unprivileged (P0) from WORKTREE's code, traced SECONDS
name=$1; wt=$2; secs=$3; here=$(cd "$(dirname "$0")" && pwd)
cd /work/main && eval "$(PYTHONPATH=src .venv/bin/python -m acorn.environment)"
out=/tmp/tr/$name; rm -rf $out
PYTHONPATH=$wt/src:$wt/ros_ws/src/acorn_ros .venv/bin/acorn bench realtime --policy checkpoints/act_compact --episodes ${EPISODES:-8} --seed 1000 --priorities 0 --unprivileged --out $out > $out.txt 2>&1 &
bench=$!
for i in $(seq 300); do pid=$(pgrep -f "sim_bridge_node.*$out/realtime_P0" | head -1); [ -n "$pid" ] && break; sleep 0.5; done
for i in $(seq 120); do child=$(pgrep -P $pid -f frame_process | head -1); [ -n "$child" ] && break; sleep 0.5; done
sleep 5; "$here/../experiments_2026-12-24d/trace.sh" $out.trace $secs
wait $bench
echo "bench pid $bench sim $pid" >> $out.txt
