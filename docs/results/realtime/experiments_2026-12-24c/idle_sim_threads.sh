#!/bin/bash
# SCHED_IDLE for every thread of the sim process but its main thread (the executor: the tick), and the frame child.
while true; do
  for pid in $(pgrep -f "acorn_ros/sim_bridge_node"); do
    for tid in $(ls /proc/$pid/task); do [ "$tid" != "$pid" ] && chrt -i -p 0 "$tid" > /dev/null 2>&1; done
  done
  for pid in $(pgrep -f "acorn.sim.frame_process"); do chrt -a -i -p 0 "$pid" > /dev/null 2>&1; done
  sleep 0.2
done
