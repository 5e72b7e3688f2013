"""One row per traced run: where the sim's tick thread waited while runnable, and its episodes' tick p99.

usage: python trace_table.py TRACE_DIR   (TRACE_DIR holds NAME.trace, NAME.trace.ps from trace.sh and
NAME.txt, the run's `acorn bench realtime` output; the traces, ~7 MB each, are not kept here)

A wait is an interval in which the sim's main thread (the control tick's: rclpy's executor) was
runnable but not on a core: "woken" from its wake-up to running, "preempted" from being switched
out runnable to running again. Counted over the 6 s traced (~300 ticks).
"""
import re
import sys
from collections import Counter
from pathlib import Path

#: name -> what differed (all: compact ACT, NORMAL, --priorities 0, render process, the policy, noise
#: and monitor nodes at nice 19 under SCHED_IDLE, recording on; 3 or 5 episodes from seed 1000)
RUNS = {
    "t1": "nodes each in a session of its own (what the launcher did); frame process nice 19",
    "t2": "nodes in one session",
    "e1": "one session; frame process SCHED_IDLE",
    "e2": "one session; frame process SCHED_IDLE; tick's process slice 10 ms",
    "e3": "one session; frame process SCHED_IDLE; tick's process slice 0.1 ms",
    "e4": "own sessions; frame process SCHED_IDLE; slice 10 ms",
    "e5": "own sessions; slice 10 ms",
    "e6": "one session; slice 10 ms (frame process nice 19)",
    "g3": "one session; frame process SCHED_IDLE; slice 100 ms (time_slice_ms)",
    "g1": "one session; frame process and the sim's middleware threads SCHED_IDLE; slice 10 ms",
    "g2": "one session; frame process and the sim's middleware threads SCHED_IDLE; slice 100 ms",
    "g4": "one session; frame process and the sim's middleware threads SCHED_IDLE (8c3efdd, --sessions shared)",
}
LINE = re.compile(r"^\s*(.+?)-(\d+)\s+\[(\d+)\]\s+\S+\s+([\d.]+): (sched_switch|sched_wakeup): (.*)$")


def sim_pid(ps: Path) -> int:
    for row in ps.read_text().splitlines():
        fields = row.split()
        if len(fields) > 7 and fields[7] == "sim_bridge_node" and fields[0] == fields[1]:
            return int(fields[0])
    raise SystemExit(f"no sim_bridge_node in {ps}")


def waits(trace: Path, tid: int) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {"woken": [], "preempted": []}
    start, kind = None, ""
    for line in trace.open():
        match = LINE.match(line)
        if not match:
            continue
        t, event, rest = float(match.group(4)), match.group(5), match.group(6)
        if event == "sched_wakeup" and f" pid={tid} " in rest and start is None:
            start, kind = t, "woken"
        elif event == "sched_switch":
            if f"prev_pid={tid} " in rest and "prev_state=R" in rest:
                start, kind = t, "preempted"
            elif f"next_pid={tid} " in rest and start is not None:
                out[kind].append((t - start) * 1e3)
                start = None
    return out


def p99s(bench: Path) -> list[float]:
    return [float(m.group(1)) for m in re.finditer(r"realtime P0.* seed \d+: .*tick p99 ([\d.]+) ms", bench.read_text())]


def main() -> None:
    folder = Path(sys.argv[1])
    print(f"{'run':<4} {'woken >1 ms':>11} {'preempted >1 ms':>15} {'>2 ms (both)':>12}  {'tick p99 per episode [ms]':<28} settings")
    for name, settings in RUNS.items():
        found = waits(folder / f"{name}.trace", sim_pid(folder / f"{name}.trace.ps"))
        over = Counter({kind: sum(w > 1 for w in values) for kind, values in found.items()})
        both2 = sum(w > 2 for values in found.values() for w in values)
        p99 = " ".join(f"{v:.1f}" for v in p99s(folder / f"{name}.txt"))
        print(f"{name:<4} {over['woken']:>11} {over['preempted']:>15} {both2:>12}  {p99:<28} {settings}")


if __name__ == "__main__":
    main()
