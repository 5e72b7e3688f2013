"""Missed steps of each real-time arm's first episode against the rest, from `acorn bench realtime`
outputs (their per-episode lines); usage: python first_episode.py OUTPUT [OUTPUT ...]."""
import re
import sys

LINE = re.compile(r"\s+(realtime .*?) seed (\d+): \w+, \d+ steps, missed (\d+),")
print(f"{'file':44s} {'arm':38s} {'first':>5s} {'others':>6s} {'episodes':>8s}")
every_arm = []  # each arm's missed steps per episode, in episode order
for path in sys.argv[1:]:
    arms: dict[str, list[int]] = {}
    for line in open(path):
        if m := LINE.match(line):
            arms.setdefault(m.group(1), []).append(int(m.group(3)))
    for arm, missed in arms.items():
        print(f"{path.split('/')[-1]:44s} {arm:38s} {missed[0]:5d} {sum(missed[1:]):6d} {len(missed):8d}")
    every_arm += arms.values()
firsts = [missed[0] for missed in every_arm]
laters = [m for missed in every_arm for m in missed[1:]]
missing_first = sum(m > 0 for m in firsts)
missing_later = sum(m > 0 for m in laters)
print(f"{len(sys.argv) - 1} files, {len(every_arm)} arms: the first episode missed steps in {missing_first} of "
      f"{len(every_arm)} arms ({100 * missing_first / len(every_arm):.0f} %, {sum(firsts)} steps), a later one in "
      f"{missing_later} of {len(laters)} ({100 * missing_later / len(laters):.1f} %, {sum(laters)} steps)")
