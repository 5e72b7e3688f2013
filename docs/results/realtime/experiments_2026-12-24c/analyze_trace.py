# Summarise a tick trace (trace_patch.diff): per call inside the tick callback, wall and CPU time and how often
# the call was off-CPU for over 1 ms; usage: python analyze_trace.py TRACE_FILE
import sys, numpy as np
rows = [l.split() for l in open(sys.argv[1])]
ev = [(n, float(a), float(b), float(c)) for n, a, b, c in rows]
ticks = [e for e in ev if e[0] == "tick" and e[3] > 0.0004]  # ticks that stepped
def inside(t):
    return [e for e in ev if e[0] != "tick" and e[1] >= t[1] and e[2] <= t[2]]
stats = {}
late_parts = {}
for t in ticks:
    for e in inside(t):
        stats.setdefault(e[0], []).append((e[2]-e[1], e[3]))
    gap = (t[2]-t[1]) - t[3]
    if gap > 0.002:
        for e in inside(t):
            g = (e[2]-e[1]) - e[3]
            if g > 0.001:
                late_parts[e[0]] = late_parts.get(e[0], 0) + 1
print("per call in a tick: wall p50/p99/max, cpu p50/p99 [ms]")
for n, v in stats.items():
    w = np.array([x[0] for x in v]) * 1e3; c = np.array([x[1] for x in v]) * 1e3
    gap = w - c
    print(f"  {n:14s} n={len(v):5d} wall {np.median(w):.2f}/{np.percentile(w,99):.2f}/{w.max():.2f}  cpu {np.median(c):.2f}/{np.percentile(c,99):.2f}  calls with wall-cpu > 1 ms: {(gap>1).sum()}")
tw = np.array([t[2]-t[1] for t in ticks])*1e3; tc = np.array([t[3] for t in ticks])*1e3
print(f"ticks {len(ticks)}: wall p50 {np.median(tw):.2f} p99 {np.percentile(tw,99):.2f}; wall-cpu > 2 ms in {(tw-tc>2).sum()}; where the gap sits: {late_parts}")
entries = np.array([t[1] for t in ticks]); d = np.diff(entries)*1e3; d = d[d < 40]
print(f"entry-to-entry periods: p50 {np.median(d):.2f} p99 {np.percentile(d,99):.2f} max {d.max():.2f}; > 22 ms: {(d>22).sum()} of {len(d)}")
