"""The core (``src/acorn``) never imports ROS: everything that needs rclpy lives in acorn_ros.

Checked twice: no import statement anywhere in the core (top level or inside a function) names a
ROS module, and every core module imports in a Python where rclpy, acorn_ros and the message
packages cannot be imported at all. A command that runs on ROS then says so instead of failing
with a traceback.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

from acorn.commands import ROS_MODULES

CORE = Path(__file__).resolve().parents[1] / "src" / "acorn"
#: Also ROS, though no core module needs it: the launch system and the rosidl Python runtime.
BLOCKED = sorted(ROS_MODULES | {"launch", "launch_ros", "rosidl_parser", "rpyutils", "rcl_interfaces"})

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


def test_a_ros_command_without_ros_says_what_to_install_and_the_rest_of_the_cli_works() -> None:
    result = _run_blocked("""
        import sys
        from acorn.cli import main
        code = main(["run", "--policy", "expert", "--episodes", "1"])
        print("exit", code)
        sys.stdout.flush()
        main(["bench", "--help"])
    """)
    assert "exit 2" in result.stdout, result.stderr[-3000:]
    assert "acorn run: error: acorn run runs on ROS 2, but" in result.stderr and "make setup" in result.stderr
    # The ROS-free benchmarks are still offered; the two that run the stack are not.
    listed = result.stdout.split("exit 2", 1)[1]
    assert "sim" in listed and "monitor" in listed and "realtime" not in listed
