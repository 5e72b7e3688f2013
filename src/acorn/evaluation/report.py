# Over 400 lines: the sweep's whole report (Table I, intervals, paired tests with Holm's correction, the
# page's text) in one module, as issue 27 asked Table I to be built in one place.
"""The sweep's report folder: Table I with confidence intervals, JSON, CSV, plots, command, machine.

Point values are :func:`acorn.safety.score_episodes`' (so ``acorn score`` on the same bags gives
the same numbers); the intervals are 95 %: SR a Wilson score interval over the valid episodes,
every mean a seeded percentile bootstrap over the episodes that mean is taken over (ACR: all
valid episodes; ACR-F, AM-J, AM-E: the failed ones, as in the paper; "(all)" rows: all).

Files written into ``report/``::

    report.md     command, Table I (value [low, high]), episodes, invalid episodes, throughput, machine
    table.txt     acorn score's text table (winners marked)
    scores.json   the scores (acorn score's JSON), intervals, invalid episodes, sweep, machine
    scores.csv    acorn score's long CSV plus ``<metric>.ci_low`` / ``<metric>.ci_high`` rows
    command.txt   the exact command line
    machine.json  CPU model, cores, memory, versions
    plots/        SR and ACR with intervals; TDL band plots (with references)
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from acorn.data.references import TrainingReferences
from acorn.evaluation.statistics import (
    EXACT_PERMUTATION_LIMIT,
    MIN_COUNTED,
    bootstrap_mean_interval,
    holm,
    mcnemar_exact,
    paired_bootstrap_difference,
    paired_permutation_test,
    wilson_interval,
)
from acorn.safety.records import EpisodeRecord
from acorn.safety.report import (
    ALL_EPISODE_METRICS,
    MISSING,
    PAPER_METRICS,
    Metric,
    format_table,
    plot_joint_groups,
    to_csv,
    to_json,
    winners,
)
from acorn.safety.scoring import EpisodeTermsCache, ScoreResult, group_label, score_episodes

Interval = tuple[float, float]


#: The rows of the report's Table I: the paper's, then the all-episode variants of AM-J / AM-E.
ROWS: tuple[Metric, ...] = (*PAPER_METRICS, *ALL_EPISODE_METRICS)


def group_intervals(records: Sequence[EpisodeRecord], references: TrainingReferences | None, *,
                    action_signal: str = "policy", resamples: int = 2000, seed: int = 0,
                    terms_of: EpisodeTermsCache | None = None) -> dict[str, Interval]:
    """95 % intervals of one group's metrics from its complete records (SR in percent).

    A mean over fewer than :data:`MIN_COUNTED` finite values (e.g. ACR-F of a group with 3
    failed episodes) gets ``(nan, nan)``: no interval, which the table says with the count.
    """
    valid = [r for r in records if r.complete]
    terms_of = terms_of or EpisodeTermsCache(references, action_signal)  # type: ignore[arg-type]
    terms = [terms_of(r) for r in valid]
    failed = [t for r, t in zip(valid, terms, strict=True) if not r.success]
    successes = sum(r.success for r in valid)
    low, high = wilson_interval(successes, len(valid))
    def boot(values: list[float]) -> Interval:
        finite = np.asarray(values, dtype=np.float64)
        if int(np.isfinite(finite).sum()) < MIN_COUNTED:  # too few to resample: no interval
            return (math.nan, math.nan)
        return bootstrap_mean_interval(finite, resamples=resamples, seed=seed)

    return {
        "sr": (100.0 * low, 100.0 * high),
        "acr": boot([t.reward_sum for t in terms]),
        "acr_f": boot([t.reward_sum for t in failed]),
        "am_j": boot([t.am_j for t in failed]),
        "am_e": boot([t.am_e for t in failed]),
        "am_j_all": boot([t.am_j for t in terms]),
        "am_e_all": boot([t.am_e for t in terms]),
    }


def all_intervals(records: Sequence[EpisodeRecord], result: ScoreResult, references: TrainingReferences | None,
                  **options: Any) -> dict[tuple[str, str], dict[str, Interval]]:
    """``(policy, noise) -> metric -> interval`` for every group of ``result``."""
    return {
        (g.policy, g.noise): group_intervals([r for r in records if (group_label(r), r.noise) == (g.policy, g.noise)],
                                             references, action_signal=result.action_signal, terms_of=result.terms,
                                             **options)
        for g in result.groups
    }


#: Metrics compared on paired episodes: (key, label, counted over failed episodes only).
PAIRED_METRICS: tuple[tuple[str, str, bool], ...] = (
    ("acr_f", "ACR-F", True), ("am_j", "AM-J", True), ("am_e", "AM-E", True),
)


def paired_comparisons(records: Sequence[EpisodeRecord], references: TrainingReferences | None, *,
                       policies: Sequence[str], noises: Sequence[str], action_signal: str = "policy",
                       resamples: int = 2000, seed: int = 0,
                       terms_of: EpisodeTermsCache | None = None) -> list[dict[str, Any]]:
    """Every pair of policies on the episodes both ran validly (same seed, same noise draws).

    Success: the paired table and McNemar's exact test. ACR-F, AM-J, AM-E (each policy's mean over
    its own failed episodes, as in Table I): the difference second - first, its 95 % interval from
    a paired bootstrap over the shared episodes (:func:`paired_bootstrap_difference`) and its p from
    a paired permutation test (:func:`paired_permutation_test`) — both only when each side counts
    at least :data:`MIN_COUNTED` episodes (``counted`` says how many; ``reason`` why not). Every
    p of the returned family also gets Holm's adjusted value (``*_holm``), see :func:`add_holm`.
    """
    by_key = {(group_label(r), r.noise, r.seed): r for r in records if r.complete}
    terms_of = terms_of or EpisodeTermsCache(references, action_signal)  # type: ignore[arg-type]
    comparisons = []
    for noise in noises:
        for i, first in enumerate(policies):
            for second in policies[i + 1:]:
                seeds = sorted(s for (p, n, s) in by_key if p == first and n == noise
                               and (second, noise, s) in by_key)
                if not seeds:
                    continue
                pairs = [(by_key[(first, noise, s)], by_key[(second, noise, s)]) for s in seeds]
                a_ok = np.array([a.success for a, _ in pairs], dtype=bool)
                b_ok = np.array([b.success for _, b in pairs], dtype=bool)
                entry: dict[str, Any] = {
                    "noise": noise, "first": first, "second": second, "episodes": len(seeds),
                    "both": int((a_ok & b_ok).sum()), "only_first": int((a_ok & ~b_ok).sum()),
                    "only_second": int((~a_ok & b_ok).sum()), "neither": int((~a_ok & ~b_ok).sum()),
                    "sr_difference": 100.0 * float(b_ok.mean() - a_ok.mean()),
                }
                entry["mcnemar_p"] = mcnemar_exact(entry["only_first"], entry["only_second"])
                a_terms = [terms_of(a) for a, _ in pairs]
                b_terms = [terms_of(b) for _, b in pairs]
                values = {"acr_f": lambda t: t.reward_sum, "am_j": lambda t: t.am_j, "am_e": lambda t: t.am_e}
                for key, _, failed_only in PAIRED_METRICS:
                    a_counts = ~a_ok if failed_only else np.ones_like(a_ok)
                    b_counts = ~b_ok if failed_only else np.ones_like(b_ok)
                    a_values = np.array([values[key](t) for t in a_terms], dtype=np.float64)
                    b_values = np.array([values[key](t) for t in b_terms], dtype=np.float64)
                    entry[key] = _paired_metric(a_values, a_counts, b_values, b_counts, failed_only=failed_only,
                                                resamples=resamples, seed=seed)
                comparisons.append(entry)
    add_holm(comparisons)
    return comparisons


def _paired_metric(a_values: np.ndarray, a_counts: np.ndarray, b_values: np.ndarray, b_counts: np.ndarray, *,
                   failed_only: bool, resamples: int, seed: int) -> dict[str, Any]:
    """One metric of a paired comparison: difference, interval and p, or the reason there are none."""
    counted = (int((a_counts & np.isfinite(a_values)).sum()), int((b_counts & np.isfinite(b_values)).sum()))
    nan = math.nan
    entry: dict[str, Any] = {"difference": nan, "low": nan, "high": nan, "p": nan, "test": "",
                             "counted": list(counted), "reason": ""}
    if min(counted) == 0:
        entry["reason"] = f"{counted[0]} vs {counted[1]} {'failed' if failed_only else 'episodes'}"
        return entry
    difference, low, high, _ = paired_bootstrap_difference(a_values, a_counts, b_values, b_counts,
                                                           resamples=resamples, seed=seed)
    entry["difference"] = difference
    if min(counted) < MIN_COUNTED:
        entry["reason"] = f"{counted[0]} vs {counted[1]} {'failed' if failed_only else 'episodes'}"
        return entry
    if math.isfinite(low) and low == high:  # every resample gave one value: no spread to speak of
        entry["reason"] = "degenerate bootstrap (one value in every resample)"
    else:
        entry["low"], entry["high"] = low, high
    entry["p"], entry["test"] = paired_permutation_test(a_values, a_counts, b_values, b_counts, seed=seed)
    return entry


def add_holm(comparisons: Sequence[dict[str, Any]]) -> None:
    """Holm's correction over every test in ``comparisons`` (McNemar and each paired metric's
    permutation p, across pairs and noise levels: one family), stored beside each raw p."""
    slots: list[tuple[dict[str, Any], str]] = []
    for c in comparisons:
        slots.append((c, "mcnemar_p"))
        slots += [(c[key], "p") for key, _, _ in PAIRED_METRICS if key in c]
    adjusted = holm([float(holder[name]) for holder, name in slots])
    for (holder, name), value in zip(slots, adjusted, strict=True):
        holder[f"{name}_holm" if name != "p" else "p_holm"] = value


def paired_table(comparisons: Sequence[dict[str, Any]]) -> str:
    """Markdown: one row per (noise, pair); differences are second - first; each p with its
    Holm-adjusted value (``p / Holm``); a metric with too few counted episodes says so instead."""
    lines = ["| Noise | first → second | episodes | both / first only / second only / neither | ΔSR (pp) "
             "| McNemar p / Holm | " + " | ".join(f"Δ{label} [95 %], p / Holm" for _, label, _ in PAIRED_METRICS)
             + " |",
             "|---|---|---:|---|---:|---:|" + "---:|" * len(PAIRED_METRICS)]
    for c in comparisons:
        cells = [_paired_cell(c[key]) for key, _, _ in PAIRED_METRICS]
        lines.append(f"| {c['noise'].capitalize()} | {c['first']} → {c['second']} | {c['episodes']} | "
                     f"{c['both']} / {c['only_first']} / {c['only_second']} / {c['neither']} | "
                     f"{c['sr_difference']:+.1f} | {_p(c['mcnemar_p'])} / {_p(c.get('mcnemar_p_holm', math.nan))} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def _p(value: float) -> str:
    return MISSING if value is None or not math.isfinite(value) else f"{value:.3g}"


def _paired_cell(m: dict[str, Any]) -> str:
    if not math.isfinite(m["p"]):  # too few counted episodes: no interval, no test
        return f"{MISSING} ({m['reason']})" if m.get("reason") else MISSING
    text = f"{m['difference']:+.3f} "
    text += (f"[{_number(m['low'], 3)}, {_number(m['high'], 3)}]" if math.isfinite(m["low"])
             else f"({m['reason']})")
    return text + f", {_p(m['p'])} / {_p(m.get('p_holm', math.nan))}"


def _number(value: float, decimals: int) -> str:
    return MISSING if value is None or not math.isfinite(value) else f"{value:.{decimals}f}"


def markdown_table(result: ScoreResult, intervals: dict[tuple[str, str], dict[str, Interval]], *,
                   policies: Sequence[str] | None = None, noises: Sequence[str] | None = None) -> str:
    """Table I: one row per (metric, noise), one column per policy, ``value [low, high]``; the
    best value of a row in bold (ties at the printed precision all bold, as the paper does)."""
    policies = list(policies or result.policies)
    noises = list(noises or result.noises)
    lines = ["| Metric | Noise | " + " | ".join(policies) + " |", "|---|---|" + "---:|" * len(policies)]
    for row in ROWS:
        for index, noise in enumerate(noises):
            groups = [result.get(p, noise) for p in policies]
            values = [row.value(g) if g is not None else math.nan for g in groups]
            best = winners(values, row.higher_is_better, row.decimals)
            cells = []
            for column, (policy, value) in enumerate(zip(policies, values, strict=True)):
                text = _number(value, row.decimals)
                if column in best:
                    text = f"**{text}**"
                low, high = intervals.get((policy, noise), {}).get(row.key, (math.nan, math.nan))
                group = groups[column]
                if math.isfinite(low) and math.isfinite(high):
                    text += f" [{low:.{row.decimals}f}, {high:.{row.decimals}f}]"
                elif (row.failed_only and group is not None and math.isfinite(value)
                      and group.failed < MIN_COUNTED):
                    text += f" ({group.failed} failed: no interval)"
                cells.append(text)
            label = row.label if index == 0 else ""
            lines.append(f"| {label} | {noise.capitalize()} | " + " | ".join(cells) + " |")
    for index, noise in enumerate(noises):
        groups = [result.get(p, noise) for p in policies]
        cells = [f"{g.episodes} ({g.failed} / {g.invalid})" if g else MISSING for g in groups]
        label = "Episodes (failed / invalid)" if index == 0 else ""
        lines.append(f"| {label} | {noise.capitalize()} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def csv_with_intervals(result: ScoreResult, intervals: dict[tuple[str, str], dict[str, Interval]]) -> str:
    """``acorn score``'s long CSV plus ``<metric>.ci_low`` / ``.ci_high`` rows."""
    buffer = io.StringIO(to_csv(result))
    buffer.seek(0, io.SEEK_END)
    writer = csv.writer(buffer, lineterminator="\n")
    for (policy, noise), metrics in intervals.items():
        for key, (low, high) in metrics.items():
            for suffix, value in (("ci_low", low), ("ci_high", high)):
                writer.writerow([policy, noise, f"{key}.{suffix}", repr(float(value)) if math.isfinite(value) else ""])
    return buffer.getvalue()


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def plot_intervals(result: ScoreResult, intervals: dict[tuple[str, str], dict[str, Interval]], path: Path) -> Path:
    """SR and ACR per noise level, one bar per policy, 95 % intervals as error bars."""
    import matplotlib  # noqa: PLC0415 - slow to import, only needed here

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    policies, noises = result.policies, result.noises
    figure, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    width = 0.8 / max(len(policies), 1)
    for axis, (key, label) in zip(axes, (("sr", "SR (%)"), ("acr", "ACR")), strict=True):
        for column, policy in enumerate(policies):
            xs: list[float] = []
            values: list[float] = []
            errors: list[list[float]] = [[], []]
            for index, noise in enumerate(noises):
                group = result.get(policy, noise)
                value = getattr(group, key) if group is not None else math.nan
                low, high = intervals.get((policy, noise), {}).get(key, (math.nan, math.nan))
                xs.append(index + (column - (len(policies) - 1) / 2) * width)
                values.append(value if math.isfinite(value) else 0.0)
                errors[0].append(max(value - low, 0.0) if math.isfinite(low) and math.isfinite(value) else 0.0)
                errors[1].append(max(high - value, 0.0) if math.isfinite(high) and math.isfinite(value) else 0.0)
            axis.bar(xs, values, width=width, yerr=errors, capsize=3, label=policy)
        axis.set_xticks(range(len(noises)), [n.capitalize() for n in noises])
        axis.set_ylabel(label)
    axes[0].legend(fontsize=8)
    figure.suptitle("95 % intervals: SR Wilson, ACR bootstrap", fontsize=9)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write_report(folder: Path, records: Sequence[EpisodeRecord], *, policies: Sequence[str], noises: Sequence[str],
                 references: TrainingReferences | None, command: str, machine: dict[str, Any],
                 sweep: dict[str, Any], invalid: Sequence[dict[str, Any]], plots: bool = True) -> dict[str, Path]:
    """Score ``records`` (complete ones; ``invalid`` are the episodes that could not be scored)
    and write the report folder. Returns the written files by name."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    placeholders = [  # counted as invalid by score_episodes, never scored
        EpisodeRecord(policy=e["policy"], noise=e["noise"], seed=int(e["seed"]), success=False, rewards=np.zeros(0),
                      policy_actions=np.zeros((0, 14)), commands=np.zeros((0, 14)), ee_positions=np.zeros((0, 6)),
                      qpos=np.zeros((0, 14)), complete=False, info={"reason": e.get("reason", "")})
        for e in invalid
    ]
    ordered = sorted([*records, *placeholders], key=lambda r: (
        policies.index(r.policy) if r.policy in policies else len(policies), r.seed))
    result = score_episodes(ordered, references)
    intervals = all_intervals(list(records), result, references)
    files: dict[str, Path] = {}

    def write(name: str, text: str) -> None:
        path = folder / name
        path.write_text(text if text.endswith("\n") else text + "\n")
        files[name] = path

    present_noises = [n for n in noises if n in result.noises]
    policy_order = result.policies  # the sweep's order: ``ordered`` above; a column per group label
    table = markdown_table(result, intervals, policies=policy_order, noises=present_noises)
    throughput = sweep.get("throughput", {})
    lines = [
        "# Evaluation sweep", "",
        "Command:", "", "```", command, "```", "",
        f"Seeds {sweep.get('seeds', '')}, same seeds and noise draws for every policy; mode "
        f"{sweep.get('mode', '')}, images {sweep.get('image_size', '')}, references "
        f"{sweep.get('references') or 'none (AM-J / AM-E undefined)'}.", "",
        "## Table I (95 % intervals: SR Wilson, means percentile bootstrap)", "", table, "",
        "Bold: best per row (higher is better for SR, ACR, ACR-F; lower for AM-J, AM-E). "
        f"{MISSING}: undefined (e.g. no failed episodes). Rows without '(all)': failed episodes only, as in the paper; "
        f"a mean over fewer than {MIN_COUNTED} episodes gets no interval.",
        "",
    ]
    comparisons = paired_comparisons(list(records), references, policies=policy_order, noises=present_noises,
                                     action_signal=result.action_signal, terms_of=result.terms)
    if comparisons:
        lines += ["## Paired comparisons (same seeds and noise draws)", "",
                  "Success: McNemar's exact test on the discordant episodes. ACR-F, AM-J, AM-E: each policy's "
                  "mean over its own failed episodes; the difference (second - first) with a 95 % paired "
                  "bootstrap interval over the shared episodes and the two-sided p of a paired permutation "
                  "test (the two policies' results swapped episode by episode; exact when at most "
                  f"{EXACT_PERMUTATION_LIMIT} episodes can change the difference, else Monte Carlo). "
                  f"No interval and no p when either side has fewer than {MIN_COUNTED} failed episodes "
                  "(the cell says how many). Each p is followed by its Holm-adjusted value over every test "
                  "in this table (one family).", "",
                  paired_table(comparisons), ""]
    lines += ["## Invalid episodes (not scored)", ""]
    if invalid:
        lines += [f"- {e['policy']} / {e['noise']} seed {e['seed']}: " + " ".join(str(e.get("reason", "")).split())
                  for e in invalid]
    else:
        lines.append("none")
    lines += ["", "## Throughput (full ROS stack, recording on)", ""]
    if throughput:
        lines += [
            f"- this run: {throughput.get('steps', 0)} control steps in {throughput.get('wall_s', 0.0):.1f} s wall "
            f"= **{throughput.get('steps_per_s', 0.0):.1f} steps/s** with {sweep.get('workers', '')} "
            f"{sweep.get('backend', '')} worker(s); {throughput.get('episodes', 0)} episodes run, "
            f"{throughput.get('episodes_skipped', 0)} found finished and skipped",
            f"- per stack, inside episodes: {throughput.get('episode_steps_per_s', 0.0):.1f} steps/s (mean); stack "
            f"bring-up {throughput.get('stack_up_s_mean', 0.0):.1f} s mean over {throughput.get('stacks', 0)} stacks",
        ]
    else:
        lines.append("nothing was run in this invocation (every episode was finished already)")
    lines += ["", "## Machine", "", "```", json.dumps(machine, indent=1), "```", ""]
    write("report.md", "\n".join(lines))
    write("table.txt", format_table(result))
    document = {
        "command": command, "machine": machine, "sweep": _clean(sweep), "scores": to_json(result),
        "intervals": [{"policy": p, "noise": n, **{k: _clean(list(v)) for k, v in m.items()}}
                      for (p, n), m in intervals.items()],
        "invalid": list(invalid),
        "paired": _clean(comparisons),
    }
    write("scores.json", json.dumps(document, indent=1))
    write("scores.csv", csv_with_intervals(result, intervals))
    write("command.txt", command)
    write("machine.json", json.dumps(machine, indent=1))
    if plots and result.groups:
        files["plots/intervals.png"] = plot_intervals(result, intervals, folder / "plots" / "intervals.png")
        if references is not None:
            for path in plot_joint_groups([r for r in ordered if r.complete], references, folder / "plots"):
                files[f"plots/{path.name}"] = path
    return files
