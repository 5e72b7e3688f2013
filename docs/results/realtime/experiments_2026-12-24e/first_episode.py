"""Missed steps of each real-time arm's first episode against the rest, from `acorn bench realtime`
outputs (their per-episode lines); usage: python first_episode.py OUTPUT [OUTPUT ...]."""
import re
import sys

LINE = re.compile(r"\s+(realtime .*?) seed (\d+): \w+, \d+ steps, missed (\d+),")
print(f"{'file':44s} {'arm':38s} {'first':>5s} {'others':>6s} {'episodes':>8s}")
totals = [0, 0, 0, 0, 0, 0]  # missed steps: first episodes, later; arms, arms whose first episode missed;
# later episodes, later episodes with a missed step
for path in sys.argv[1:]:
    arms: dict[str, list[int]] = {}
    for line in open(path):
        if m := LINE.match(line):
            arms.setdefault(m.group(1), []).append(int(m.group(3)))
    for arm, missed in arms.items():
        print(f"{path.split('/')[-1]:44s} {arm:38s} {missed[0]:5d} {sum(missed[1:]):6d} {len(missed):8d}")
        totals = [totals[0] + missed[0], totals[1] + sum(missed[1:]), totals[2] + 1, totals[3] + (missed[0] > 0),
                  totals[4] + len(missed) - 1, totals[5] + sum(m > 0 for m in missed[1:])]
print(f"{len(sys.argv) - 1} files, {totals[2]} arms: the first episode missed steps in {totals[3]} of {totals[2]} arms "
      f"({100 * totals[3] / totals[2]:.0f} %, {totals[0]} steps), a later one in {totals[5]} of {totals[4]} "
      f"({100 * totals[5] / totals[4]:.1f} %, {totals[1]} steps)")
