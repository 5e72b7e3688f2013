#!/bin/bash
while true; do
  for pid in $(pgrep -f "acorn.sim.frame_process"); do chrt -a -i -p 0 "$pid" > /dev/null 2>&1; done
  sleep 0.2
done
