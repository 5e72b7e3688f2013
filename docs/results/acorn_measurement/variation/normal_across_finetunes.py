"""NORMAL (100 episodes, seeds 1000-1099, full ROS stack) of every fine-tune of A, C and E.

Reads the two sweeps' ``scores.csv`` (the seed-7 arms of ``../sweep_normal_100ep`` and the
re-collected-data fine-tunes of ``sweep_normal_100ep``) and prints SR, ACR-F, AM-J, AM-E (failed episodes) and AM-J (all) per
fine-tune, each arm's spread across its fine-tunes, and the pooled SR with its Wilson interval.
Run: python docs/results/acorn_measurement/variation/normal_across_finetunes.py
"""

from __future__ import annotations

import csv
from pathlib import Path

from acorn.evaluation.statistics import wilson_interval

HERE = Path(__file__).resolve().parent
SWEEPS = {"s7": HERE.parent / "sweep_normal_100ep" / "scores.csv", "d2": HERE / "sweep_normal_100ep" / "scores.csv"}
#: arm -> (sweep, policy label) of each of its fine-tunes
FINE_TUNES = {
    "A": [("s7", "A"), ("d2", "A_d2s7"), ("d2", "A_d2s8")],
    "C": [("s7", "C"), ("d2", "C_d2s7")],
    "E": [("s7", "E"), ("d2", "E_d2s7")],
}


def scores(path: Path) -> dict[tuple[str, str], float]:
    with path.open() as handle:
        return {(row["policy"], row["metric"]): float(row["value"]) for row in csv.DictReader(handle)}


def main() -> None:
    table = {name: scores(path) for name, path in SWEEPS.items()}
    print("| arm | fine-tune | SR (%) | ACR-F | AM-J | AM-E | AM-J (all episodes) |")
    print("|---|---|---:|---:|---:|---:|---:|")
    pooled = {}
    for arm, runs in FINE_TUNES.items():
        srs = []
        for sweep, label in runs:
            got = table[sweep]
            srs.append(got[(label, "sr")])
            print(f"| {arm} | {label} | {got[(label, 'sr')]:.0f} | {got[(label, 'acr_f')]:.1f} | "
                  f"{got[(label, 'am_j')]:.3f} | {got[(label, 'am_e')]:.4f} | {got[(label, 'am_j_all')]:.3f} |")
        wins = round(sum(srs))  # 100 episodes each: SR in percent = successes
        low, high = wilson_interval(wins, 100 * len(srs))
        pooled[arm] = (min(srs), max(srs), wins, 100 * len(srs), low, high)
    print()
    print("| arm | fine-tunes | SR range (pp) | pooled SR [95 % Wilson] |")
    print("|---|---:|---:|---:|")
    for arm, (low_sr, high_sr, wins, total, low, high) in pooled.items():
        print(f"| {arm} | {total // 100} | {low_sr:.0f}–{high_sr:.0f} ({high_sr - low_sr:.0f}) | "
              f"{wins}/{total} = {100 * wins / total:.1f} % [{100 * low:.0f}, {100 * high:.0f}] |")


if __name__ == "__main__":
    main()
