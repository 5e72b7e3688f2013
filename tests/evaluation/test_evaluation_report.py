"""The report folder: Table I with intervals, JSON, CSV, command, machine, invalid episodes."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from acorn.evaluation.report import group_intervals, markdown_table, write_report
from acorn.evaluation.statistics import bootstrap_mean_interval, wilson_interval
from acorn.safety import score_episodes
from acorn.safety.records import EpisodeRecord

COMMAND = "acorn eval --policy act=ckpt/act --policy acorn=ckpt/acorn --noise normal --episodes 4 --out x"


def _record(policy: str, seed: int, success: bool, reward: float, steps: int = 10) -> EpisodeRecord:
    rng = np.random.default_rng(seed)
    actions = rng.normal(size=(steps, 14))
    return EpisodeRecord(policy=policy, noise="normal", seed=seed, success=success,
                         rewards=np.full(steps, reward / steps), policy_actions=actions, commands=actions,
                         ee_positions=rng.normal(size=(steps, 6)), qpos=actions)


@pytest.fixture
def records() -> list[EpisodeRecord]:
    return [_record("act", s, s % 2 == 0, 100.0 + 10 * s) for s in range(4)] + [
        _record("acorn", s, s != 1, 120.0 + 5 * s) for s in range(4)]


def _write(tmp_path: Path, records: list[EpisodeRecord], invalid: list[dict]) -> dict[str, Path]:
    sweep = {"seeds": "0..3", "mode": "lockstep", "image_size": "120x160", "workers": 2, "backend": "local",
             "throughput": {"steps": 80, "wall_s": 4.0, "steps_per_s": 20.0, "episodes": 8, "episodes_skipped": 0,
                            "episode_steps_per_s": 25.0, "stacks": 2, "stack_up_s_mean": 9.0}}
    return write_report(tmp_path / "report", records, policies=["act", "acorn"], noises=["normal"],
                        references=None, command=COMMAND, machine={"cpu_model": "test cpu", "logical_cores": 2},
                        sweep=sweep, invalid=invalid, plots=False)


def test_sr_interval_is_wilson_over_valid_episodes_in_percent(records: list[EpisodeRecord]) -> None:
    intervals = group_intervals([r for r in records if r.policy == "act"], None)
    low, high = wilson_interval(2, 4)
    assert intervals["sr"] == pytest.approx((100 * low, 100 * high))


def test_acr_f_interval_is_a_bootstrap_over_failed_episodes_only() -> None:
    act = [_record("act", s, s % 3 == 0, 100.0 + 10 * s) for s in range(12)]  # 8 failed
    intervals = group_intervals(act, None)
    failed_sums = np.array([r.rewards.sum() for r in act if not r.success])
    assert intervals["acr_f"] == pytest.approx(bootstrap_mean_interval(failed_sums))
    assert intervals["acr"] == pytest.approx(bootstrap_mean_interval(np.array([r.rewards.sum() for r in act])))
    assert all(math.isnan(v) for v in intervals["am_j"])  # no references: undefined, not invented


def test_a_failed_only_mean_over_fewer_than_the_minimum_gets_no_interval(records: list[EpisodeRecord]) -> None:
    intervals = group_intervals([r for r in records if r.policy == "act"], None)  # 2 failed of 4
    assert all(math.isnan(v) for v in intervals["acr_f"])
    assert all(math.isnan(v) for v in intervals["acr"])  # 4 episodes in all: below the minimum too


def test_markdown_table_has_paper_rows_values_and_intervals(records: list[EpisodeRecord]) -> None:
    result = score_episodes(records)
    intervals = {(g.policy, g.noise): group_intervals([r for r in records if r.policy == g.policy], None)
                 for g in result.groups}
    table = markdown_table(result, intervals)
    lines = table.splitlines()
    assert lines[0] == "| Metric | Noise | act | acorn |"
    sr = next(line for line in lines if line.startswith("| SR (%)"))
    low, high = (100 * v for v in wilson_interval(3, 4))
    assert f"**75.00** [{low:.2f}, {high:.2f}]" in sr and "50.00 [" in sr
    assert [line.split("|")[1].strip() for line in lines[2:7]] == ["SR (%)", "ACR", "ACR-F", "AM-J", "AM-E"]


def test_report_records_the_command_machine_and_throughput(tmp_path: Path, records: list[EpisodeRecord]) -> None:
    files = _write(tmp_path, records, [])
    markdown = files["report.md"].read_text()
    assert COMMAND in markdown and files["command.txt"].read_text().strip() == COMMAND
    assert "**20.0 steps/s**" in markdown and "test cpu" in markdown
    assert json.loads(files["machine.json"].read_text())["cpu_model"] == "test cpu"
    document = json.loads(files["scores.json"].read_text())
    assert document["command"] == COMMAND and document["sweep"]["throughput"]["steps_per_s"] == 20.0


def test_json_and_csv_carry_the_intervals(tmp_path: Path, records: list[EpisodeRecord]) -> None:
    files = _write(tmp_path, records, [])
    document = json.loads(files["scores.json"].read_text())
    act = next(i for i in document["intervals"] if i["policy"] == "act")
    assert act["sr"] == pytest.approx([100 * v for v in wilson_interval(2, 4)])
    rows = list(csv.reader(files["scores.csv"].read_text().splitlines()))
    by_metric = {(r[0], r[2]): r[3] for r in rows[1:]}
    assert float(by_metric[("act", "sr.ci_low")]) == pytest.approx(act["sr"][0])
    assert float(by_metric[("act", "sr")]) == 50.0
    assert by_metric[("act", "am_j.ci_low")] == ""  # undefined without references


def test_invalid_episodes_are_listed_and_counted_but_not_scored(tmp_path: Path, records: list[EpisodeRecord]) -> None:
    invalid = [{"policy": "act", "noise": "normal", "seed": 4, "reason": "node sim_bridge_node died (exit -9)"}]
    files = _write(tmp_path, records, invalid)
    markdown = files["report.md"].read_text()
    assert "act / normal seed 4: node sim_bridge_node died (exit -9)" in markdown
    document = json.loads(files["scores.json"].read_text())
    act = next(g for g in document["scores"]["groups"] if g["policy"] == "act")
    assert act["episodes"] == 4 and act["invalid"] == 1 and act["sr"] == 50.0
    assert "| Episodes (failed / invalid) | Normal | 4 (2 / 1) | 4 (1 / 0) |" in markdown


def test_interval_plot_is_written(tmp_path: Path, records: list[EpisodeRecord]) -> None:
    sweep = {"throughput": {}}
    files = write_report(tmp_path / "report", records, policies=["act", "acorn"], noises=["normal"],
                         references=None, command=COMMAND, machine={}, sweep=sweep, invalid=[], plots=True)
    assert files["plots/intervals.png"].stat().st_size > 1000


def test_paired_comparison_counts_discordant_episodes_and_tests_them(records: list[EpisodeRecord]) -> None:
    from acorn.evaluation.report import paired_comparisons
    from acorn.evaluation.statistics import mcnemar_exact

    [entry] = paired_comparisons(records, None, policies=["act", "acorn"], noises=["normal"])
    # act succeeds on seeds 0, 2; acorn on 0, 2, 3
    assert (entry["both"], entry["only_first"], entry["only_second"], entry["neither"]) == (2, 0, 1, 1)
    assert entry["mcnemar_p"] == mcnemar_exact(0, 1) == 1.0
    assert entry["sr_difference"] == pytest.approx(25.0)
    # ACR-F over each policy's own failed episodes: act fails 1, 3 (110, 130); acorn fails 1 (125)
    assert entry["acr_f"]["difference"] == pytest.approx(125.0 - 120.0)


def test_paired_comparison_leaves_out_episodes_one_policy_lacks(records: list[EpisodeRecord]) -> None:
    from acorn.evaluation.report import paired_comparisons

    partial = [r for r in records if not (r.policy == "acorn" and r.seed == 3)]
    [entry] = paired_comparisons(partial, None, policies=["act", "acorn"], noises=["normal"])
    assert entry["episodes"] == 3


def test_report_has_the_paired_section(tmp_path: Path, records: list[EpisodeRecord]) -> None:
    files = _write(tmp_path, records, [])
    text = files["report.md"].read_text()
    assert "## Paired comparisons" in text
    assert "| Normal | act → acorn | 4 | 2 / 0 / 1 / 1 |" in text
    assert json.loads(files["scores.json"].read_text())["paired"][0]["only_second"] == 1


def test_a_sweep_of_another_task_gets_its_intervals_and_paired_section(tmp_path: Path, records: list[EpisodeRecord]) -> None:
    """Columns of a non-default task are labelled ``policy @ task``; the report's intervals and paired
    tests once looked records up by the bare label and printed neither for an insertion sweep."""
    insertion = [dataclasses.replace(r, task="insertion") for r in records]
    files = _write(tmp_path, insertion, [])
    text = files["report.md"].read_text()
    assert "| Metric | Noise | act @ insertion | acorn @ insertion |" in text
    low, high = (100 * v for v in wilson_interval(2, 4))
    assert f"50.00 [{low:.2f}, {high:.2f}]" in text
    assert "| Normal | act @ insertion → acorn @ insertion | 4 | 2 / 0 / 1 / 1 |" in text


def test_make_mains_case_of_one_vs_two_failures_prints_no_interval_or_p(tmp_path: Path) -> None:
    # make main's first run: 10 episodes each, act failed 1, acorn 2, failures with constant
    # rewards, so a bootstrap gave "+49.000 [49.000, 49.000], p 0.000".
    records = [_record("act", s, s != 3, 40.0 if s == 3 else 400.0) for s in range(10)] + [
        _record("acorn", s, s not in (3, 6), 89.0 if s in (3, 6) else 400.0) for s in range(10)]
    files = _write(tmp_path, records, [])
    text = files["report.md"].read_text()
    assert "— (1 vs 2 failed)" in text
    assert "49.000 [" not in text and "p 0.000" not in text and ", 0 /" not in text
    document = json.loads(files["scores.json"].read_text())
    acr_f = document["paired"][0]["acr_f"]
    assert acr_f["p"] is None and acr_f["low"] is None and acr_f["counted"] == [1, 2]
    # Table I: the failed-only means keep their value but get no interval
    assert "(1 failed: no interval)" in text and "(2 failed: no interval)" in text


def test_a_degenerate_bootstrap_prints_no_interval_but_a_permutation_p(tmp_path: Path) -> None:
    from acorn.evaluation.report import paired_comparisons

    # 6 failed episodes each, every failure's reward the same per policy: the bootstrap of the
    # difference is one value in every resample (no interval); the permutation p is exact.
    records = [_record("act", s, False, 40.0) for s in range(6)] + [
        _record("acorn", s, False, 89.0) for s in range(6)]
    [entry] = paired_comparisons(records, None, policies=["act", "acorn"], noises=["normal"])
    acr_f = entry["acr_f"]
    assert acr_f["difference"] == pytest.approx(49.0)
    assert math.isnan(acr_f["low"]) and "degenerate" in acr_f["reason"]
    assert acr_f["test"].startswith("exact") and acr_f["p"] == pytest.approx(2 / 64)
    files = _write(tmp_path, records, [])
    assert "+49.000 (degenerate bootstrap" in files["report.md"].read_text()


def test_every_p_of_the_paired_table_gets_holms_correction(records: list[EpisodeRecord]) -> None:
    from acorn.evaluation.report import paired_comparisons
    from acorn.evaluation.statistics import holm

    rng = np.random.default_rng(1)
    many = [_record("act", s, bool(rng.random() < 0.4), float(rng.normal(100, 20))) for s in range(40)] + [
        _record("acorn", s, bool(rng.random() < 0.4), float(rng.normal(120, 20))) for s in range(40)]
    [entry] = paired_comparisons(many, None, policies=["act", "acorn"], noises=["normal"])
    raw = [entry["mcnemar_p"], entry["acr_f"]["p"], entry["am_j"]["p"], entry["am_e"]["p"]]
    held = [entry["mcnemar_p_holm"], entry["acr_f"]["p_holm"], entry["am_j"]["p_holm"], entry["am_e"]["p_holm"]]
    expected = holm(raw)
    assert math.isfinite(raw[1])  # enough failures on both sides for ACR-F's test
    for got, want in zip(held, expected, strict=True):
        assert (math.isnan(got) and math.isnan(want)) or got == pytest.approx(want)
    assert held[0] >= raw[0] and held[1] >= raw[1]


def test_the_report_computes_each_episodes_terms_once(tmp_path: Path, records: list[EpisodeRecord],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Table I, its intervals and the paired tests read one set of per-episode terms (each costs
    the episode's nearest-reference queries), not one per use."""
    from acorn.safety import scoring

    calls: list[tuple[str, int]] = []
    real = scoring.episode_terms

    def counted(record: EpisodeRecord, *args: object, **kwargs: object) -> scoring.EpisodeTerms:
        calls.append((record.policy, record.seed))
        return real(record, *args, **kwargs)  # type: ignore[arg-type]

    from acorn.evaluation import report

    monkeypatch.setattr(scoring, "episode_terms", counted)
    monkeypatch.setattr(report, "episode_terms", counted, raising=False)  # wherever a module took it by name
    _write(tmp_path, records, [])
    assert sorted(calls) == sorted((r.policy, r.seed) for r in records)  # every record once
