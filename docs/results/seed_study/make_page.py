"""Write docs/results/seed_study/README.md from the per-episode files the study copied here.

Usage: python docs/results/seed_study/make_page.py (from the repository root). Reads
episodes/<fine-tune>.csv (``acorn score --episodes-csv`` of its LIGHT/NORMAL/HEAVY sweep),
episodes/<fine-tune>.nonoise.txt (``acorn rollout`` without noise) and train/<fine-tune>/ (its
training log); writes the page. Nothing on the page is typed by hand.

The analysis treats the fine-tune as a random effect: an arm's value at a level is the mean over
its fine-tunes of each fine-tune's value, and its interval (and an arm-versus-arm difference's)
comes from a bootstrap that resamples the fine-tunes of each arm and, inside them, the rollout
seeds (shared by every fine-tune, so a pair of arms is compared on the same resampled seeds). With
fewer than MIN_FINETUNES fine-tunes of an arm, no interval over fine-tunes is printed (one
fine-tune says nothing about the next one's spread).
"""

from __future__ import annotations

import csv
import math
import re
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: Fine-tunes whose process was ended between sessions and resumed from their last checkpoint (the
#: loop's randomness is a function of (seed, step); tests/policy/test_training.py checks that a resumed
#: run continues as the uninterrupted one); their /usr/bin/time covers the resumed part only.
RESUMED = {"E_s7": 750, "A_s8": 750, "C_s8": 750, "E_s8": 750, "A_s9": 250, "C_s9": 250}
ARMS = {"A": "ACORN, the paper's literal reading (hinge averaged over steps; A_s7 is shipped as acorn_compact)",
        "C": "ACT's own objective, L1 + 10 KL (the baseline of the same budget)",
        "E": "ACORN, hinge averaged over steps x joints (the reading shipped as acorn_compact_elements)"}
LEVELS = ("light", "normal", "heavy")
MIN_FINETUNES = 3  # fewer: no interval over fine-tunes (the issue asks for three; two say little of a spread)
MIN_FAILED = 5  # fewer failed episodes in a fine-tune: its failure-conditioned means are not used
RESAMPLES = 4000
PLANNED = 9  # A, C, E x seeds 7, 8, 9 (run.sh)
PAIRS = (("A", "C"), ("E", "C"), ("A", "E"))


def read_episodes(path: Path) -> dict[str, dict[int, dict[str, float]]]:
    """level -> seed -> {success, reward_sum, am_j, am_e} of one fine-tune."""
    table: dict[str, dict[int, dict[str, float]]] = {}
    with path.open() as handle:
        for row in csv.DictReader(handle):
            values = {key: float(row[key]) if row[key] != "" else math.nan
                      for key in ("success", "reward_sum", "am_j", "am_e")}
            table.setdefault(row["noise"], {})[int(row["seed"])] = values
    return table


def nonoise(path: Path) -> tuple[int, int] | None:
    match = re.search(r"success_rate=[\d.]+ \((\d+)/(\d+)\)", path.read_text()) if path.is_file() else None
    return (int(match.group(1)), int(match.group(2))) if match else None


def wilson(successes: int, n: int) -> tuple[float, float]:
    if n == 0:
        return math.nan, math.nan
    z = 1.959964
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return 100 * (centre - half), 100 * (centre + half)


def finetune_value(episodes: dict[int, dict[str, float]], seeds: np.ndarray, metric: str) -> float:
    """A fine-tune's value at one level over ``seeds`` (indices may repeat): SR in percent, or the
    mean of ``metric`` over its failed episodes (NaN below MIN_FAILED failures)."""
    rows = [episodes[int(seed)] for seed in seeds]
    if metric == "sr":
        return 100.0 * float(np.mean([r["success"] for r in rows]))
    failed = [r[metric] for r in rows if r["success"] == 0 and math.isfinite(r[metric])]
    return float(np.mean(failed)) if len(failed) >= MIN_FAILED else math.nan


def arm_value(finetunes: list[dict[int, dict[str, float]]], seeds: np.ndarray, metric: str) -> float:
    values = [finetune_value(f, seeds, metric) for f in finetunes]
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if len(finite) == len(values) else math.nan


def bootstrap(arms: dict[str, list[dict[int, dict[str, float]]]], seeds: np.ndarray, metric: str,
              statistic: tuple[str, ...], rng: np.random.Generator) -> tuple[float, float]:
    """95 % percentile interval of an arm's value (one name) or a difference (two names)."""
    draws = []
    for _ in range(RESAMPLES):
        picked_seeds = rng.choice(seeds, size=len(seeds), replace=True)
        values = []
        for name in statistic:
            finetunes = arms[name]
            chosen = [finetunes[i] for i in rng.integers(0, len(finetunes), size=len(finetunes))]
            values.append(arm_value(chosen, picked_seeds, metric))
        value = values[0] if len(values) == 1 else values[0] - values[1]
        if math.isfinite(value):
            draws.append(value)
    if len(draws) < RESAMPLES * 0.9:
        return math.nan, math.nan
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(low), float(high)


def main() -> int:
    files = sorted((HERE / "episodes").glob("*.csv"))
    if not files:
        print("no episodes/*.csv yet: run docs/results/seed_study/run.sh first", file=sys.stderr)
        return 1
    finetunes: dict[str, dict[str, dict[str, dict[int, dict[str, float]]]]] = {}
    for path in files:
        name = path.stem
        finetunes.setdefault(name.split("_s")[0], {})[name] = read_episodes(path)
    rng = np.random.default_rng(0)
    lines = ["# The seed study: three arms, each fine-tuned with several seeds, at every noise level",
             "",
             "Generated by `python docs/results/seed_study/make_page.py` from `episodes/` and `train/` (copied there by",
             "`bash docs/results/seed_study/run.sh`, which trains, evaluates and copies; resumable); do not edit by hand.",
             "",
             "Every fine-tune starts from `checkpoints/act_compact` on the same 50 demonstrations (collected once for",
             "the study), 1000 steps of batch 32 at lr 1e-5, one thread, two fine-tunes at a time; it differs from the",
             "others of its arm only by its seed (validation split, batch order, dropout, negatives). Each is evaluated",
             "through the ROS stack (`acorn eval --composed`, lockstep, recording on) at LIGHT, NORMAL and HEAVY,",
             "100 episodes per level on seeds 1000-1099 (the same seeds and noise draws for every fine-tune), and 50",
             "episodes without noise in-process (seeds 2000-2049).",
             "",
             f"**Evaluated so far: {len(files)} of {PLANNED} fine-tunes** (seeds 7, 8, 9 of each arm, two at a time; the",
             "rest are run by the same command, which resumes).",
             "",
             "| arm | objective | fine-tunes here |",
             "|---|---|---|"]
    for arm, text in ARMS.items():
        names = ", ".join(sorted(finetunes.get(arm, {}))) or "none yet"
        lines.append(f"| {arm} | {text} | {names} |")
    lines += ["", "## Per fine-tune", "",
              "SR [95 % Wilson] per level; the failure-conditioned means (the paper's ACR-F, AM-J, AM-E) over the",
              f"failed episodes (— below {MIN_FAILED} failures).", "",
              "| fine-tune | no noise | level | SR (%) | failed | ACR-F | AM-J | AM-E |",
              "|---|---:|---|---:|---:|---:|---:|---:|"]
    for arm in ARMS:
        for name, levels in sorted(finetunes.get(arm, {}).items()):
            quiet = nonoise(HERE / "episodes" / f"{name}.nonoise.txt")
            for index, level in enumerate(LEVELS):
                episodes = levels.get(level, {})
                if not episodes:
                    continue
                seeds = np.array(sorted(episodes))
                wins = int(sum(episodes[s]["success"] for s in seeds))
                low, high = wilson(wins, len(seeds))
                cells = [f"{finetune_value(episodes, seeds, m):.{d}f}" if math.isfinite(finetune_value(episodes, seeds, m))
                         else "—" for m, d in (("reward_sum", 1), ("am_j", 4), ("am_e", 4))]
                quiet_text = f"{quiet[0]}/{quiet[1]}" if quiet and index == 0 else ""
                lines.append(f"| {name if index == 0 else ''} | {quiet_text} | {level} | {100 * wins / len(seeds):.0f} "
                             f"[{low:.0f}, {high:.0f}] | {len(seeds) - wins} | " + " | ".join(cells) + " |")
    lines += ["", "## Per arm, the fine-tune as a random effect", "",
              "An arm's value: the mean over its fine-tunes. Interval: bootstrap over its fine-tunes and, inside them,",
              f"the rollout seeds ({RESAMPLES} resamples, 95 % percentile); none with fewer than {MIN_FINETUNES} fine-tunes.",
              "Spread: the lowest and highest fine-tune.", "",
              "| arm | level | fine-tunes | SR (%) [95 %] | SR spread | ACR-F | AM-J | AM-E |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
    arms_at: dict[str, dict[str, list[dict[int, dict[str, float]]]]] = {}
    for level in LEVELS:
        arms_at[level] = {arm: [levels[level] for levels in finetunes.get(arm, {}).values() if level in levels]
                          for arm in ARMS}
        for arm in ARMS:
            group = arms_at[level][arm]
            if not group:
                continue
            seeds = np.array(sorted(group[0]))
            sr = arm_value(group, seeds, "sr")
            if len(group) >= MIN_FINETUNES:
                low, high = bootstrap(arms_at[level], seeds, "sr", (arm,), rng)
                interval = f" [{low:.1f}, {high:.1f}]"
            else:
                count = "one fine-tune" if len(group) == 1 else f"{len(group)} fine-tunes"
                interval = f" ({count}; no interval below {MIN_FINETUNES})"
            each = [finetune_value(f, seeds, "sr") for f in group]
            cells = []
            for metric, decimals in (("reward_sum", 1), ("am_j", 4), ("am_e", 4)):
                value = arm_value(group, seeds, metric)
                cells.append(f"{value:.{decimals}f}" if math.isfinite(value) else "—")
            lines.append(f"| {arm} | {level} | {len(group)} | {sr:.1f}{interval} | {min(each):.0f}–{max(each):.0f} | "
                         + " | ".join(cells) + " |")
    lines += ["", "## Arm against arm", "",
              "Difference of the arms' values (first minus second) with the bootstrap above, both arms on the same",
              f"resampled seeds; printed only when both arms have at least {MIN_FINETUNES} fine-tunes. An interval that",
              "holds 0 is no evidence of a difference.", "",
              "| pair | level | ΔSR (pp) [95 %] | ΔACR-F | ΔAM-J | ΔAM-E |", "|---|---|---:|---:|---:|---:|"]
    for first, second in PAIRS:
        for level in LEVELS:
            arms = arms_at[level]
            if len(arms.get(first, [])) < MIN_FINETUNES or len(arms.get(second, [])) < MIN_FINETUNES:
                lines.append(f"| {first} − {second} | {level} | — ({len(arms.get(first, []))} and "
                             f"{len(arms.get(second, []))} fine-tunes) | | | |")
                continue
            seeds = np.array(sorted(arms[first][0]))
            cells = []
            for metric, decimals in (("sr", 1), ("reward_sum", 1), ("am_j", 4), ("am_e", 4)):
                diff = arm_value(arms[first], seeds, metric) - arm_value(arms[second], seeds, metric)
                low, high = bootstrap(arms, seeds, metric, (first, second), rng)
                cells.append(f"{diff:+.{decimals}f} [{low:+.{decimals}f}, {high:+.{decimals}f}]"
                             if math.isfinite(diff) and math.isfinite(low) else "—")
            lines.append(f"| {first} − {second} | {level} | " + " | ".join(cells) + " |")
    lines += ["", "## Training", "", "Wall and CPU time of each fine-tune (`/usr/bin/time`; two at a time, other work beside",
              "them, and some stopped with SIGSTOP while benchmarks and CI ran, so wall overstates the training's own time:",
              "CPU is the measure): `train/<fine-tune>/*.time`; the training logs: `train/<fine-tune>/train_log.csv`.", ""]
    for path in sorted((HERE / "train").glob("*/*.time")):
        name = path.parent.name
        resumed = f" (resumed at step {RESUMED[name]}: the time of the part after the resume only)" if name in RESUMED else ""
        lines.append(f"- {path.read_text().strip()}{resumed}")
    (HERE / "README.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {HERE / 'README.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
