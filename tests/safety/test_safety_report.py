"""Table I layout, JSON / CSV export and plots on synthetic records."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from acorn.safety import TrainingReferences, score_episodes
from acorn.safety.report import format_table, plot_joint_groups, to_csv, to_json, winners


def _records(make_record):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    records = []
    for policy in ("act", "act-acorn"):
        for noise in ("light", "heavy"):
            for seed in range(3):
                records.append(make_record(rng, policy=policy, noise=noise, seed=seed,
                                           success=seed == 0 or (policy == "act" and seed == 1),
                                           steps=20))
    records.append(make_record(rng, policy="act", noise="none", success=True, steps=10))
    return records


def test_winner_ties_are_all_marked_and_nan_never_wins() -> None:
    assert winners([62.2, 62.2], True, 2) == {0, 1}
    assert winners([0.3, float("nan"), 0.2], False, 3) == {2}
    assert winners([0.3, float("nan")], False, 3) == set()


def test_table_has_policies_side_by_side_and_marks_winners(references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    table = format_table(score_episodes(_records(make_record), references))
    header = table.splitlines()[0].split()
    assert header == ["Metric", "Noise", "act", "act-acorn"]
    light_sr = [line for line in table.splitlines() if line.split()[:1] == ["Light"]][0]
    assert light_sr.split() == ["Light", "66.67*", "33.33"]
    assert "ACR-F" in table and "AM-J" in table and "AM-E" in table and "TDL high-prio." in table


def test_table_shows_a_dash_for_undefined_values(references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    table = format_table(score_episodes(_records(make_record), references))
    none_rows = [line for line in table.splitlines() if line.split()[:2] == ["ACR-F", "None"]
                 or (line.strip().startswith("None") and "—" in line)]
    assert none_rows  # act/none has no failed episode, act-acorn/none has no episode at all


def test_empty_result_prints_a_message() -> None:
    assert format_table(score_episodes([])) == "no episodes to score"


def test_json_is_valid_and_uses_null_for_undefined(references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    document = json.loads(json.dumps(to_json(score_episodes(_records(make_record), references))))
    none_group = next(g for g in document["groups"] if g["noise"] == "none")
    assert none_group["acr_f"] is None and none_group["sr"] == 100.0
    assert len(document["joint_names"]) == 14 and "high_priority" in document["joint_groups"]


def test_csv_has_one_row_per_metric(references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    rows = list(csv.DictReader(io.StringIO(to_csv(score_episodes(_records(make_record), references)))))
    sr = [r for r in rows if r["metric"] == "sr" and r["policy"] == "act" and r["noise"] == "light"]
    assert len(sr) == 1 and float(sr[0]["value"]) == 200 / 3


def test_plots_are_written_per_group_and_noise(tmp_path: Path, references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    records = [r for r in _records(make_record) if r.noise == "heavy"]
    paths = plot_joint_groups(records, references, tmp_path)
    assert sorted(p.name for p in paths) == ["tdl_high_priority_heavy.png", "tdl_secondary_heavy.png"]
    assert all(p.stat().st_size > 1000 for p in paths)
