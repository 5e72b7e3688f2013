"""How much of the sim's tick's waiting the launcher's own threads cause, per traced run.

usage: python launcher_waits.py TRACE_DIR NAME [NAME ...]   (TRACE_DIR/NAME.trace and NAME.trace.ps
from ../experiments_2026-12-24d/trace.sh, NAME.txt the `acorn bench realtime` output, whose last line
names the bench's pid: the launcher; the traces, ~20 MB each, are not kept here)

A wait is an interval in which the tick's thread was runnable but not on a core (as in
trace_table.py). Per run: the waits over 1 ms; in how many a launcher thread was the one the tick
was switched out for, or held the tick's core meanwhile; the same for the waits while the sim steps
(in half-seconds in which its tick thread ran at least STEPPING_MS per second: between episodes it
runs about a third of that); the launcher's time on a core, its main thread's and the others', and
how much of the main thread's came in runs over 20 ms; its threads' scheduling classes (from the
ps snapshot taken with the trace).

The exp3.sh beside this file made the traced runs: `EPISODES=8 exp3.sh NAME WORKTREE 20`, a
20 s trace from 5 s after the real-time arm's frame process started.
"""
import re
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "experiments_2026-12-24d"))
from trace_table import LINE, sim_pid  # noqa: E402

#: A half-second in which the tick's thread ran at least this many ms per second is one of an episode.
STEPPING_MS = 90.0
BIN_S = 0.5


def launcher_pid(output: Path) -> int:
    match = re.search(r"^bench pid (\d+)", output.read_text(), re.M)
    if match is None:
        raise SystemExit(f"{output} does not name the bench's pid")
    return int(match.group(1))


def run(folder: Path, name: str) -> str:
    ps = folder / f"{name}.trace.ps"
    tick, launcher = sim_pid(ps), launcher_pid(folder / f"{name}.txt")
    owner, classes = {}, Counter()  # tid -> pid; the launcher's threads by class
    for row in ps.read_text().splitlines()[1:]:
        fields = row.split()
        if len(fields) > 7:
            owner[int(fields[1])] = int(fields[0])
            if int(fields[0]) == launcher:
                classes[f"{fields[7]} {fields[4]}"] += 1
    running: dict[int, tuple[int, float]] = {}
    segments, waits, pending, first, last = [], [], None, None, 0.0
    for line in open(folder / f"{name}.trace"):
        match = LINE.match(line)
        if not match:
            continue
        cpu, t, event, rest = int(match.group(3)), float(match.group(4)), match.group(5), match.group(6)
        first = t if first is None else first
        last = t
        if event == "sched_switch":
            following = int(re.search(r"next_pid=(\d+)", rest).group(1))
            if cpu in running:
                segments.append((cpu, *running[cpu], t))
            running[cpu] = (following, t)
            if f"prev_pid={tick} " in rest and "prev_state=R" in rest:
                pending = (t, cpu, following)
            elif f"next_pid={tick} " in rest and pending is not None:
                waits.append((pending[0], t, pending[1], pending[2]))
                pending = None
        elif event == "sched_wakeup" and f" pid={tick} " in rest and pending is None:
            pending = (t, int(re.search(r"target_cpu=(\d+)", rest).group(1)), -1)
    tick_busy = Counter()
    for _, tid, a, b in segments:
        if tid == tick:
            tick_busy[int((a - first) / BIN_S)] += b - a
    stepping = {k for k, v in tick_busy.items() if v / BIN_S * 1e3 >= STEPPING_MS}
    long = [w for w in waits if w[1] - w[0] > 1e-3]
    counts = Counter()
    for start, end, cpu, to in long:
        held = any(core == cpu and owner.get(tid) == launcher and min(b, end) > max(a, start)
                   for core, tid, a, b in segments)
        in_episode = int((start - first) / BIN_S) in stepping
        counts["all"] += 1
        counts["launcher"] += owner.get(to) == launcher or held
        counts["stepping"] += in_episode
        counts["stepping launcher"] += in_episode and (owner.get(to) == launcher or held)
    by_thread = Counter()
    for _, tid, a, b in segments:
        if owner.get(tid) == launcher:
            by_thread["main" if tid == launcher else "others"] += b - a
            by_thread["main, runs over 20 ms"] += (b - a) * (tid == launcher and b - a > 0.02)
    return (f"{name}: {last - first:.1f} s traced ({len(stepping) * BIN_S:.1f} s stepping); waits > 1 ms: "
            f"{counts['all']}, {counts['launcher']} with a launcher thread switched to or on the core; while "
            f"stepping {counts['stepping']}, {counts['stepping launcher']}; launcher on a core: main thread "
            f"{by_thread['main'] * 1e3:.0f} ms (in runs over 20 ms: {by_thread['main, runs over 20 ms'] * 1e3:.0f} ms), "
            f"others {by_thread['others'] * 1e3:.0f} ms; its threads: "
            + ", ".join(f"{k} x{v}" for k, v in sorted(classes.items())))


if __name__ == "__main__":
    for name in sys.argv[2:]:
        print(run(Path(sys.argv[1]), name))
