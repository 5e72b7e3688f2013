#!/bin/bash
# usage: trace.sh OUT SECONDS  -- records sched_switch/wakeup on all CPUs
T=/sys/kernel/tracing
echo 0 > $T/tracing_on
echo > $T/trace
echo 30000 > $T/buffer_size_kb
echo mono > $T/trace_clock
echo 'sched:sched_switch sched:sched_wakeup sched:sched_waking sched:sched_migrate_task' > $T/set_event
echo 1 > $T/tracing_on
sleep $2
echo 0 > $T/tracing_on
cat $T/trace > $1
echo > $T/set_event
ps -eLo pid,tid,sid,pgid,cls,ni,pri,comm,args > $1.ps 2>/dev/null
