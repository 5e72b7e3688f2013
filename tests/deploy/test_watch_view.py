from acorn.deploy.watch_view import format_diagnostic, format_safety

VALUES = {"episode_id": "2", "step": "17", "am_j_step": "0.0123", "am_j_mean": "0.01", "am_e_step": "nan",
          "am_e_mean": "nan", "chunk_jump": "0.5", "inference_latency_ms": "12.34", "observation_age_ms": "0.0",
          "tdl_outside": "left_arm_elbow", "status": "WARN", "alerts": "chunk_jump 0.5 > 0.2"}


def test_safety_line_shows_status_terms_means_and_band_joints():
    line = format_safety(VALUES).splitlines()[0]
    assert line.startswith("[WARN ] ep 2 step   17 | AM-J 0.0123 (mean 0.0100)")
    assert "AM-E n/a m (mean n/a)" in line and "lat 12.3 ms" in line and "TDL left_arm_elbow" in line


def test_alerts_get_their_own_line():
    assert format_safety(VALUES).splitlines()[1] == "  ! chunk_jump 0.5 > 0.2"


def test_ok_step_without_alerts_is_one_line():
    assert len(format_safety({**VALUES, "alerts": "", "status": "OK"}).splitlines()) == 1


def test_diagnostic_line_names_level_and_message():
    assert format_diagnostic(3, "acorn: safety monitor", "no step for 2.0 s") == (
        "[STALE] acorn: safety monitor: no step for 2.0 s"
    )
