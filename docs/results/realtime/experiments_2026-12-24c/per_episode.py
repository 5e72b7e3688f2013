# Per-episode tick p99 of each arm of an `acorn bench realtime` output; usage: python per_episode.py OUTPUT
import re, sys, statistics as st
arms = {}
for line in open(sys.argv[1]):
    m = re.match(r"\s+(realtime .*?) seed (\d+): (\w+), (\d+) steps, missed (\d+), tick p99 ([\d.]+) ms", line)
    if m:
        arms.setdefault(m.group(1), []).append((float(m.group(6)), int(m.group(5))))
for arm, v in arms.items():
    p = sorted(x for x, _ in v)
    print(f"{arm:40s} n={len(p)} p99 per ep: min {p[0]:.1f} median {st.median(p):.1f} max {p[-1]:.1f}; <=22: {sum(x<=22 for x in p)}/{len(p)}; missed {sum(m for _,m in v)}")
