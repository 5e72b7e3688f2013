"""The Docker images install through the same setup path CI runs (no engine here to build them)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run_lines(dockerfile: str) -> list[str]:
    text = (ROOT / "docker" / dockerfile).read_text().replace("\\\n", " ")
    return [line for line in text.splitlines() if line.startswith("RUN ")]


def test_ci_runs_the_readme_test_command_which_runs_setup() -> None:
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in readme
    assert "\nmake test\n" in ci
    makefile = (ROOT / "Makefile").read_text()
    assert "\ntest: setup\n" in makefile


def test_plain_image_installs_with_make_setup_and_runs_the_main_job() -> None:
    assert any("make setup" in line for line in _run_lines("Dockerfile"))
    assert 'CMD ["make", "main"]' in (ROOT / "docker" / "Dockerfile").read_text()


def test_ros_image_installs_with_make_setup_and_builds_the_workspace() -> None:
    lines = _run_lines("Dockerfile.ros")
    setup_lines = [line for line in lines if "make setup" in line]
    # the venv's colcon (make colcon), so the node scripts' shebang is the venv's Python
    assert setup_lines and "make setup colcon" in setup_lines[0] and "colcon build" not in setup_lines[0]
    assert "REQUIREMENTS=requirements-core.txt" in setup_lines[0]
    core = (ROOT / "requirements-core.txt").read_text()
    assert "ros-jazzy" not in core, "the ROS base provides rclpy; core requirements must not"


def test_both_images_put_the_venv_on_path_and_their_run_lines_size_shared_memory() -> None:
    for dockerfile in ("Dockerfile", "Dockerfile.ros"):
        text = (ROOT / "docker" / dockerfile).read_text()
        assert "ENV PATH=/opt/acorn/.venv/bin:$PATH" in text, dockerfile
        runs = [line for line in text.splitlines() if "docker run" in line]
        assert runs and all("--shm-size=" in line for line in runs), dockerfile
    readme = (ROOT / "docker" / "README.md").read_text()
    assert all("--shm-size=" in line for line in readme.splitlines() if "docker run" in line)
