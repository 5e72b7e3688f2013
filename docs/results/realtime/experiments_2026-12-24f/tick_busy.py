"""The sim's tick thread's time on a core per half-second of a traced run [ms per second], one
number per half-second, and the launcher's main thread's runs over 20 ms (when, how long).

usage: python tick_busy.py TRACE_DIR NAME   (as launcher_waits.py)
"""
import re
import sys
from collections import Counter
from pathlib import Path

from launcher_waits import BIN_S, LINE, launcher_pid, sim_pid

folder, name = Path(sys.argv[1]), sys.argv[2]
tick, launcher = sim_pid(folder / f"{name}.trace.ps"), launcher_pid(folder / f"{name}.txt")
running: dict[int, tuple[int, float]] = {}
busy, long_runs, first = Counter(), [], None
for line in open(folder / f"{name}.trace"):
    match = LINE.match(line)
    if not match or match.group(5) != "sched_switch":
        continue
    cpu, t = int(match.group(3)), float(match.group(4))
    first = t if first is None else first
    if cpu in running:
        tid, since = running[cpu]
        if tid == tick:
            busy[int((since - first) / BIN_S)] += t - since
        elif tid == launcher and t - since > 0.02:
            long_runs.append((since - first, t - since))
    running[cpu] = (int(re.search(r"next_pid=(\d+)", match.group(6)).group(1)), t)
print(f"{name}: tick thread ms per second, per {BIN_S} s:")
print(" ".join(f"{busy[k] / BIN_S * 1e3:.0f}" for k in range(max(busy) + 1)))
print("launcher main thread runs over 20 ms (s into the trace: ms): "
      + ", ".join(f"{at:.2f}: {ms * 1e3:.0f}" for at, ms in long_runs))
