"""No-noise success of every fine-tune of A, C and E (seeds 2000-2049), paired by seed.

Reads the ``acorn rollout`` listings (``<arm>_nonoise.txt``) and prints each fine-tune's count,
then McNemar's exact test between arms on the same seeds, per fine-tune and pooled (the same
seed of each fine-tune counted as its own pair).
Run: python docs/results/acorn_measurement/variation/nonoise_paired.py
"""

from __future__ import annotations

import re
from pathlib import Path

from acorn.evaluation.statistics import mcnemar_exact, wilson_interval

HERE = Path(__file__).resolve().parent
ARMS = HERE.parent / "arms"
#: fine-tune -> listing, per arm: seed 7 on the first collection, seeds 7 and 8 on the re-collected data
RUNS = {
    "A": {"s7": ARMS / "A_nonoise.txt", "d2s7": HERE / "A_d2s7_nonoise.txt", "d2s8": HERE / "A_d2s8_nonoise.txt"},
    "C": {"s7": ARMS / "C_nonoise.txt", "d2s7": HERE / "C_d2s7_nonoise.txt"},
    "E": {"s7": ARMS / "E_nonoise.txt", "d2s7": HERE / "E_d2s7_nonoise.txt"},
}
LINE = re.compile(r"seed\s+(\d+): success=(\d)")


def outcomes(path: Path) -> dict[int, bool]:
    return {int(m.group(1)): m.group(2) == "1" for m in LINE.finditer(path.read_text())}


def main() -> None:
    table = {arm: {run: outcomes(path) for run, path in runs.items()} for arm, runs in RUNS.items()}
    print("| arm | " + " | ".join(f"fine-tune {r}" for r in ("s7", "d2s7", "d2s8")) + " | pooled [95 % Wilson] |")
    print("|---|---:|---:|---:|---:|")
    for arm, runs in table.items():
        cells = [f"{sum(runs[r].values())}/{len(runs[r])}" if r in runs else "–" for r in ("s7", "d2s7", "d2s8")]
        wins = sum(sum(o.values()) for o in runs.values())
        total = sum(len(o) for o in runs.values())
        low, high = wilson_interval(wins, total)
        print(f"| {arm} | " + " | ".join(cells) + f" | {wins}/{total} = {100 * wins / total:.0f} % [{100 * low:.0f}, {100 * high:.0f}] |")
    print()
    print("| pair | fine-tunes paired | first only / second only | McNemar p |")
    print("|---|---|---:|---:|")
    for first, second in (("A", "C"), ("A", "E"), ("E", "C")):
        shared = [r for r in table[first] if r in table[second]]
        only_first = only_second = 0
        for run in shared:
            a, b = table[first][run], table[second][run]
            only_first += sum(a[s] and not b[s] for s in a)
            only_second += sum(b[s] and not a[s] for s in a)
        print(f"| {first} vs {second} | {', '.join(shared)} | {only_first} / {only_second} | {mcnemar_exact(only_first, only_second):.3f} |")


if __name__ == "__main__":
    main()
