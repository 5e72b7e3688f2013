#!/bin/bash
# exp2.sh NAME OTHERS_SLICE_US [bench args...]: current code (wt_bench), shared sessions; slice the other nodes externally
name=$1; others=$2; shift 2
cd /work/main && eval "$(PYTHONPATH=src .venv/bin/python -m acorn.environment)"
out=/tmp/tr/$name; rm -rf $out
PYTHONPATH=/work/wt_bench/src:/work/wt_bench/ros_ws/src/acorn_ros .venv/bin/acorn bench realtime --policy checkpoints/act_compact --episodes ${EPISODES:-5} --seed 1000 --priorities 0 --background-nice 19 --background-scheduler idle --render process --sessions shared "$@" --out $out > $out.txt 2>&1 &
bench=$!
for i in $(seq 300); do pid=$(pgrep -f "sim_bridge_node.*$out/realtime_P0" | head -1); [ -n "$pid" ] && break; sleep 0.5; done
for i in $(seq 120); do child=$(pgrep -P $pid -f frame_process | head -1); [ -n "$child" ] && break; sleep 0.5; done
sleep 1
if [ "$others" != 0 ]; then for n in acorn_policy_node noise_injector_node safety_monitor_node; do
  p=$(pgrep -f "$n.*$out/realtime_P0" | head -1); .venv/bin/python /tmp/tr/slice.py $p $others; done; fi
if [ -n "$SIMIDLE" ]; then for t in /proc/$pid/task/*; do t=${t##*/}; [ $t != $pid ] && chrt -i -p 0 $t; done; fi
sleep 4; /tmp/tr/trace.sh $out.trace 6
wait $bench
grep "realtime P0 seed" $out.txt | sed 's/.*tick p99/p99/'
python3 /tmp/tr/analyze.py $out.trace $pid 2>/dev/null | head -3
