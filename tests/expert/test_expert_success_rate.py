import pytest

from acorn.expert.evaluate import evaluate


@pytest.mark.slow
def test_replayed_expert_succeeds_on_at_least_95_of_100_seeds():
    report = evaluate(range(100))
    assert report.success_rate >= 0.95, report.summary()


def test_report_counts_successes_and_tracking_error_for_two_seeds():
    report = evaluate([0, 1])
    assert report.successes == [True, True]
    assert 0.0 < report.mean_tracking_error < report.max_tracking_error
    assert "2/2 = 100.0 %" in report.summary()


@pytest.mark.slow
def test_replayed_insertion_expert_succeeds_on_at_least_90_of_100_seeds():
    report = evaluate(range(100), "insertion")
    assert report.success_rate >= 0.90, report.summary()


def test_insertion_expert_inserts_the_peg_on_two_seeds():
    report = evaluate([0, 1], "insertion")
    assert report.successes == [True, True], report.summary()
