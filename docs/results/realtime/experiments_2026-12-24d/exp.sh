#!/bin/bash
# exp.sh NAME LAUNCHER_PYTHONPATH KNOBS...   knobs: childidle, slice=US (sim threads), childslice=US
name=$1; pp=$2; shift 2
cd /work/main && eval "$(PYTHONPATH=src .venv/bin/python -m acorn.environment)"
out=/tmp/tr/$name; rm -rf $out
PYTHONPATH=$pp .venv/bin/acorn bench realtime --policy checkpoints/act_compact --episodes ${EPISODES:-3} --seed 1000 --priorities 0 --background-nice 19 --background-scheduler idle --render process --out $out > $out.txt 2>&1 &
bench=$!
for i in $(seq 300); do pid=$(pgrep -f "sim_bridge_node.*$out/realtime_P0" | head -1); [ -n "$pid" ] && break; sleep 0.5; done
# the frame child appears once the sim starts its episode stack
for i in $(seq 120); do child=$(pgrep -P $pid -f frame_process | head -1); [ -n "$child" ] && break; sleep 0.5; done
sleep 1
for k in "$@"; do case $k in
  childidle) chrt -a -i -p 0 $child ;;
  slice=*) .venv/bin/python /tmp/tr/slice.py $pid ${k#slice=} ;;
  childslice=*) .venv/bin/python /tmp/tr/slice.py $child ${k#childslice=} ;;
esac; done
sleep 6; /tmp/tr/trace.sh $out.trace 6
wait $bench
grep "realtime P0 seed\|^realtime P0 " $out.txt
python3 /tmp/tr/analyze.py $out.trace $pid | head -4
