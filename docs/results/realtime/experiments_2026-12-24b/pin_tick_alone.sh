#!/usr/bin/env bash
# experiment: the sim's main thread (its executor: the tick) and DDS threads on CPU 1; every other thread of the sim and every other node on CPU 0
while true; do
  for pid in $(pgrep -f "lib/acorn_ros/sim_bridge_node"); do
    for task in /proc/$pid/task/*; do
      tid=${task##*/}; name=$(cat $task/comm 2>/dev/null)
      if [ "$tid" = "$pid" ] || [[ "$name" == dds.* ]]; then cpu=1; else cpu=0; fi
      taskset -p -c $cpu $tid > /dev/null 2>&1
    done
  done
  for pid in $(pgrep -f "lib/acorn_ros/(acorn_policy_node|noise_injector_node|safety_monitor_node)"); do taskset -a -p -c 0 $pid > /dev/null 2>&1; done
  sleep 0.3
done
