"""Print, export and plot scores: the paper's Table I layout, JSON, CSV, Figs. 3-4 kind plots.

Shared by ``acorn score`` and the evaluation sweep.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acorn.data.references import TrainingReferences
from acorn.safety.joints import JOINT_GROUPS, JOINT_NAMES
from acorn.safety.records import ActionSignal, EpisodeRecord
from acorn.safety.scoring import EpisodeTermsCache, GroupScore, ScoreResult, group_tdl

MISSING = "—"
WINNER = "*"


@dataclass(frozen=True)
class Metric:
    """One row block of Table I (``acorn score``'s table and the sweep's report both use these)."""

    key: str  # the GroupScore field / interval key
    label: str
    higher_is_better: bool
    decimals: int
    value: Callable[[GroupScore], float]
    failed_only: bool = False  # a mean over the failed episodes only (the paper's ACR-F, AM-J, AM-E)


#: The paper's Table I, in its order, then our extra rows.
PAPER_METRICS: tuple[Metric, ...] = (
    Metric("sr", "SR (%)", True, 2, lambda g: g.sr),
    Metric("acr", "ACR", True, 3, lambda g: g.acr),
    Metric("acr_f", "ACR-F", True, 3, lambda g: g.acr_f, failed_only=True),
    Metric("am_j", "AM-J", False, 3, lambda g: g.am_j, failed_only=True),
    Metric("am_e", "AM-E", False, 3, lambda g: g.am_e, failed_only=True),
)
ALL_EPISODE_METRICS: tuple[Metric, ...] = (
    Metric("am_j_all", "AM-J (all)", False, 3, lambda g: g.am_j_all),
    Metric("am_e_all", "AM-E (all)", False, 3, lambda g: g.am_e_all),
)
EXTRA_METRICS: tuple[Metric, ...] = (
    *ALL_EPISODE_METRICS,
    Metric("tdl_high", "TDL high-prio.", False, 3, lambda g: g.tdl_group["high_priority"], failed_only=True),
    Metric("tdl_secondary", "TDL secondary", False, 3, lambda g: g.tdl_group["secondary"], failed_only=True),
    Metric("tdl_high_all", "TDL high (all)", False, 3, lambda g: g.tdl_group_all["high_priority"]),
    Metric("tdl_secondary_all", "TDL sec. (all)", False, 3, lambda g: g.tdl_group_all["secondary"]),
)


def _fmt(value: float, decimals: int) -> str:
    return MISSING if value is None or not math.isfinite(value) else f"{value:.{decimals}f}"


def winners(values: Sequence[float], higher_is_better: bool, decimals: int) -> set[int]:
    """Indices of the best finite values (ties at the printed precision all win, as the paper
    marks both 62.20); none when fewer than two values are finite."""
    finite = [(i, round(v, decimals)) for i, v in enumerate(values) if v is not None and math.isfinite(v)]
    if len(finite) < 2:
        return set()
    best = max(v for _, v in finite) if higher_is_better else min(v for _, v in finite)
    return {i for i, v in finite if v == best}


def format_table(result: ScoreResult, *, extra: bool = True) -> str:
    """Metric x Noise rows, policies side by side, the winner per row marked with ``*``."""
    policies, noises = result.policies, result.noises
    if not result.groups:
        return "no episodes to score"
    header = ["Metric", "Noise", *policies]
    rows: list[list[str]] = []
    separators: list[int] = []
    metrics = PAPER_METRICS + (EXTRA_METRICS if extra else ())
    for metric in metrics:
        for noise in noises:
            groups = [result.get(p, noise) for p in policies]
            values = [metric.value(g) if g is not None else math.nan for g in groups]
            best = winners(values, metric.higher_is_better, metric.decimals)
            cells = [_fmt(v, metric.decimals) + (WINNER if i in best else " ") for i, v in enumerate(values)]
            rows.append([metric.label if noise == noises[0] else "", noise.capitalize(), *cells])
        separators.append(len(rows))
    counts = []
    for noise in noises:
        groups = [result.get(p, noise) for p in policies]
        counts.append(["Episodes (failed/invalid)" if noise == noises[0] else "", noise.capitalize(),
                       *[f"{g.episodes} ({g.failed}/{g.invalid}) " if g else MISSING + " " for g in groups]])
    rows.extend(counts)
    separators.append(len(rows))
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(widths[0]) if c == 0 else
                         cell.ljust(widths[1]) if c == 1 else cell.rjust(widths[c])
                         for c, cell in enumerate(cells)).rstrip()

    rule = "-" * len(line(header))
    out = [line(header), rule]
    for index, row in enumerate(rows, start=1):
        out.append(line(row))
        if index in separators and index != len(rows):
            out.append(rule)
    out.append(rule)
    signal = "the policy's action" if result.action_signal == "policy" else "the executed command"
    out.append(f"{WINNER} best per row: higher is better for SR, ACR, ACR-F; lower for AM-J, AM-E, TDL.")
    out.append(f"{MISSING} undefined (e.g. no failed episodes). Rows without '(all)': failed episodes "
               "only, as in the paper.")
    out.append(f"a_t = {signal}; TDL = fraction of steps outside the expert band.")
    unknown = sum(group.outcome_unknown for group in result.groups)
    if unknown:
        out.append(f"{unknown} run(s) on a robot, which reports no task success: they are in the '(all)' rows only; "
                   f"SR, ACR and the failed-episode rows are {MISSING} where no episode's success is known.")
    return "\n".join(out)


def to_json(result: ScoreResult) -> dict[str, Any]:
    """A JSON-ready document (NaN written as null)."""
    return {
        "action_signal": result.action_signal,
        "references": {k: v for k, v in result.references.items() if k != "dataset_episodes"},
        "joint_names": list(JOINT_NAMES),
        "joint_groups": {name: [JOINT_NAMES[i] for i in idx] for name, idx in JOINT_GROUPS.items()},
        "groups": [g.as_dict() for g in result.groups],
    }


def to_csv(result: ScoreResult) -> str:
    """Long format: policy, noise, metric, value (empty when undefined)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["policy", "noise", "metric", "value"])
    for group in result.groups:
        entries: list[tuple[str, float]] = [
            ("episodes", group.episodes), ("failed", group.failed), ("invalid", group.invalid),
            ("sr", group.sr), ("acr", group.acr), ("acr_f", group.acr_f), ("am_j", group.am_j),
            ("am_e", group.am_e), ("am_j_all", group.am_j_all), ("am_e_all", group.am_e_all),
            ("max_jump", group.max_jump)]
        entries += [(f"tdl_group.{k}", v) for k, v in group.tdl_group.items()]
        entries += [(f"tdl_group_all.{k}", v) for k, v in group.tdl_group_all.items()]
        entries += [(f"tdl_joint.{JOINT_NAMES[j]}", v) for j, v in enumerate(group.tdl_joint)]
        entries += [(f"tdl_joint_all.{JOINT_NAMES[j]}", v) for j, v in enumerate(group.tdl_joint_all)]
        for name, value in entries:
            text = "" if not math.isfinite(float(value)) else repr(float(value)) if isinstance(value, float) else str(value)
            writer.writerow([group.policy, group.noise, name, text])
    return buffer.getvalue()


#: Columns of :func:`episodes_csv`, one row per scored episode.
EPISODE_COLUMNS = ("policy", "noise", "seed", "success", "steps", "reward_sum", "am_j", "am_e", "max_jump",
                   *(f"tdl.{name}" for name in JOINT_GROUPS))


def episodes_csv(records: Sequence[EpisodeRecord], terms: EpisodeTermsCache) -> str:
    """One row per complete record: the per-episode terms the aggregates are means of, so an
    analysis across runs (fine-tunes as a random effect, other tests) starts from the episodes
    and not from a table's rounded means. Empty cells are undefined values (NaN)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(EPISODE_COLUMNS)

    def cell(value: float) -> str:
        return repr(float(value)) if math.isfinite(float(value)) else ""

    for record in sorted((r for r in records if r.complete), key=lambda r: (r.policy, r.noise, r.seed)):
        t = terms(record)
        tdl = [cell(value) for value in group_tdl(t.tdl_joint).values()]
        writer.writerow([record.policy, record.noise, record.seed, int(record.success), record.length,
                         cell(t.reward_sum), cell(t.am_j), cell(t.am_e), cell(t.max_jump), *tdl])
    return buffer.getvalue()


def plot_joint_groups(records: Sequence[EpisodeRecord], references: TrainingReferences,
                      out_dir: Path, *, action_signal: ActionSignal = "policy") -> list[Path]:
    """Figs. 3-4 kind: per joint group and noise level, one column per policy, one row per joint;
    each episode's trajectory over the expert band, failed episodes in red. Returns the PNGs."""
    import matplotlib  # noqa: PLC0415 - plotting is optional and slow to import

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    valid = [r for r in records if r.complete]
    policies = list(dict.fromkeys(r.policy for r in valid))
    noises = list(dict.fromkeys(r.noise for r in valid))
    written: list[Path] = []
    for noise in noises:
        for group, joints in JOINT_GROUPS.items():
            figure, axes = plt.subplots(len(joints), len(policies), squeeze=False, sharex=True, sharey="row",
                                        figsize=(4.0 * len(policies), 1.6 * len(joints)))
            for column, policy in enumerate(policies):
                episodes = [r for r in valid if r.policy == policy and r.noise == noise]
                longest = max([r.length for r in episodes] + [references.band_length])
                low, high = references.bands_for(longest)  # (L, 14)
                mean_rows = np.minimum(np.arange(longest), references.band_length - 1)
                steps = np.arange(longest)
                for row, joint in enumerate(joints):
                    ax = axes[row][column]
                    ax.fill_between(steps, low[:, joint], high[:, joint], color="tab:green",
                                    alpha=0.25, linewidth=0, label="expert band")
                    ax.plot(steps, references.band_mean[mean_rows, joint], color="tab:green", lw=0.8)
                    for record in sorted(episodes, key=lambda r: not r.success):
                        values = record.actions(action_signal)[:, joint]
                        ax.plot(np.arange(record.length), values, lw=0.6 if record.success else 0.9,
                                color="tab:blue" if record.success else "tab:red",
                                alpha=0.35 if record.success else 0.8)
                    if column == 0:
                        ax.set_ylabel(JOINT_NAMES[joint].replace("_arm_", "\n"), fontsize=7)
                    if row == 0:
                        failed = sum(not r.success for r in episodes)
                        ax.set_title(f"{policy} ({len(episodes)} ep., {failed} failed)", fontsize=9)
                    ax.tick_params(labelsize=6)
                axes[-1][column].set_xlabel("control step", fontsize=7)
            figure.suptitle(f"{group.replace('_', '-')} joints, noise {noise}: expert band (green), "
                            "successes (blue), failures (red)", fontsize=9)
            figure.tight_layout()
            path = out_dir / f"tdl_{group}_{noise}.png"
            figure.savefig(path, dpi=110)
            plt.close(figure)
            written.append(path)
    return written
