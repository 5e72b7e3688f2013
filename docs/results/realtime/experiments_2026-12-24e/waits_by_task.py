"""Who held the core while the sim's tick thread waited, runnable, for over 1 ms: each such wait of a
traced run (experiments_2026-12-24d's trace.sh), the task it was switched out for, and the tasks that
ran on that core meanwhile (ms), with their scheduling class from the ps snapshot taken with the trace.

usage: python waits_by_task.py TRACE_DIR NAME   (TRACE_DIR/NAME.trace and NAME.trace.ps; the traces,
~7 MB each, are not kept here)
"""
import re
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "experiments_2026-12-24d"))
from trace_table import LINE, sim_pid  # noqa: E402

folder, name = Path(sys.argv[1]), sys.argv[2]
tick = sim_pid(folder / f"{name}.trace.ps")
task = {}  # tid -> "comm (class)"
for row in (folder / f"{name}.trace.ps").read_text().splitlines()[1:]:
    fields = row.split()
    if len(fields) > 7:
        task[int(fields[1])] = f"{fields[7]}{'[' + ' '.join(fields[9:11]) + ']' if fields[7] == 'python' else ''} ({fields[4]})"
running: dict[int, tuple[int, float]] = {}  # cpu -> (tid, since)
segments = []  # (cpu, tid, start, end)
waits = []  # (start, end, cpu, kind, switched to)
pending = None
for line in open(folder / f"{name}.trace"):
    match = LINE.match(line)
    if not match:
        continue
    cpu, t, event, rest = int(match.group(3)), float(match.group(4)), match.group(5), match.group(6)
    if event == "sched_switch":
        following = int(re.search(r"next_pid=(\d+)", rest).group(1))
        if cpu in running:
            segments.append((cpu, *running[cpu], t))
        running[cpu] = (following, t)
        if f"prev_pid={tick} " in rest and "prev_state=R" in rest:
            pending = (t, cpu, "preempted", task.get(following, str(following)))
        elif f"next_pid={tick} " in rest and pending is not None:
            waits.append((pending[0], t, pending[1], pending[2], pending[3]))
            pending = None
    elif event == "sched_wakeup" and f" pid={tick} " in rest and pending is None:
        pending = (t, int(re.search(r"target_cpu=(\d+)", rest).group(1)), "woken", "-")
total = Counter()
print(f"{name}: the tick's waits over 1 ms (tick thread {tick})")
for start, end, cpu, kind, to in waits:
    if end - start <= 1e-3:
        continue
    held = Counter()
    for core, tid, a, b in segments:
        overlap = min(b, end) - max(a, start)
        if core == cpu and overlap > 0:
            held[task.get(tid, str(tid))] += overlap * 1e3
    total.update(held)
    print(f"  {kind:9s} {(end - start) * 1e3:4.1f} ms, cpu {cpu}, switched to {to}; held by "
          + ", ".join(f"{who} {ms:.1f}" for who, ms in held.most_common(2)))
print("  in all: " + ", ".join(f"{who} {ms:.1f} ms" for who, ms in total.most_common(6)))
