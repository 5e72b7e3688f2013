"""The core (``src/acorn``) never imports ROS: everything that needs rclpy lives in acorn_ros.

Checked three ways: no file of the core names the ROS package at all (not in an import, a string
or an ``importlib`` call) and no import statement anywhere in it (top level or inside a function)
names a ROS module; every core module imports in a Python where rclpy, acorn_ros and the message
packages cannot be imported at all; and in an environment where the ROS package is not installed
(the venv's packages without it) ``acorn --help`` says which commands are missing and how to
install them, a ROS command says so instead of failing with a traceback, and the rest works.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

from acorn.commands import ROS_COMMANDS

CORE = Path(__file__).resolve().parents[1] / "src" / "acorn"
#: Top-level modules of ROS 2 and of this repository's ROS package.
BLOCKED = sorted({"acorn_ros", "acorn_interfaces", "rclpy", "rosidl_runtime_py", "ament_index_python",
                  "builtin_interfaces", "diagnostic_msgs", "geometry_msgs", "rosgraph_msgs", "sensor_msgs", "std_msgs",
                  "std_srvs", "trajectory_msgs", "launch", "launch_ros", "rosidl_parser", "rpyutils", "rcl_interfaces"})

# Made unimportable before anything else runs (a meta-path finder that refuses them).
BLOCKER = textwrap.dedent(f"""
    import importlib.abc, sys
    BLOCKED = {BLOCKED!r}
    class NoRos(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {{name!r}} (blocked by the test)", name=name)
            return None
    sys.meta_path.insert(0, NoRos())
""")


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def test_no_core_module_has_an_import_of_a_ros_module() -> None:
    offending = [
        f"{path.relative_to(CORE.parent)}:{line}: import {module}"
        for path in sorted(CORE.rglob("*.py"))
        for line, module in _imported_modules(path)
        if module.split(".")[0] in BLOCKED
    ]
    assert offending == []
    assert len(list(CORE.rglob("*.py"))) > 80  # the walk saw the core


def test_no_core_file_names_the_ros_package() -> None:
    files = [path for path in sorted(CORE.rglob("*")) if path.is_file() and "__pycache__" not in path.parts]
    offending = [f"{path.relative_to(CORE.parent)}:{number}"
                 for path in files for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1)
                 if "acorn_ros" in line]
    assert offending == []
    assert len(files) > 80


def _run_blocked(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", BLOCKER + textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=300, check=False)


def test_every_core_module_imports_where_rclpy_and_acorn_ros_cannot_be_imported() -> None:
    result = _run_blocked("""
        import importlib, pkgutil
        import acorn
        names = [m.name for m in pkgutil.walk_packages(acorn.__path__, "acorn.")]
        for name in names:
            importlib.import_module(name)
        try:
            import rclpy
        except ModuleNotFoundError:
            print("blocked", len(names))
    """)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.split()[0] == "blocked" and int(result.stdout.split()[1]) > 80


def _without_the_ros_package(tmp_path: Path) -> dict[str, str]:
    """An environment whose packages are this venv's but the ROS package (its code, metadata and
    editable-install hooks): a site folder of links to every other entry, read with ``python -S``."""
    site = tmp_path / "site"
    site.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        if "acorn_ros" not in entry.name and not entry.name.endswith(".pth"):
            (site / entry.name).symlink_to(entry)
    return {**os.environ, "PYTHONPATH": f"{CORE.parent}{os.pathsep}{site}"}


def _acorn(arguments: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``acorn ARGUMENTS`` in ``env`` (read with ``python -S``), or as installed when None."""
    flags = ["-S"] if env is not None else []
    return subprocess.run([sys.executable, *flags, "-m", "acorn.cli", *arguments], capture_output=True, text=True,
                          timeout=300, env=env, check=False)


def test_without_the_ros_package_the_cli_says_what_is_missing_and_the_rest_works(tmp_path: Path) -> None:
    env = _without_the_ros_package(tmp_path)
    found = subprocess.run([sys.executable, "-S", "-c", "import importlib.util as u; print(u.find_spec('acorn_ros'))"],
                           capture_output=True, text=True, env=env, check=True)
    assert found.stdout.strip() == "None"  # really not installed there
    helped = _acorn(["--help"], env)
    assert helped.returncode == 0, helped.stderr
    text = " ".join(helped.stdout.split())
    assert f"not installed here: {', '.join(ROS_COMMANDS)}" in text and "make setup" in text
    ran = _acorn(["run", "--policy", "expert", "--episodes", "1"], env)
    assert ran.returncode == 2 and "acorn run: runs on ROS 2 and is not installed here" in ran.stderr
    assert "Traceback" not in ran.stderr
    # The ROS-free benchmarks are still offered; those that run the stack are not.
    bench = _acorn(["bench", "--help"], env)
    assert bench.returncode == 0, bench.stderr
    assert "sim" in bench.stdout and "monitor" in bench.stdout and "realtime" not in bench.stdout


def test_with_the_ros_package_its_commands_are_the_clis() -> None:
    helped = _acorn(["--help"])
    assert helped.returncode == 0 and "not installed" not in helped.stdout
    listed = helped.stdout.split("positional arguments:")[1]
    assert all(f"    {name} " in listed for name in ROS_COMMANDS)
    bench = _acorn(["bench", "--help"])
    assert "realtime" in bench.stdout and "stack" in bench.stdout
