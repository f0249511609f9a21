"""The import graph points down only: a module imports from its own floor or below, never above.

Floors, bottom first (the data flow sensors -> observation -> policy -> action -> controller -> joint targets,
with the shared types at the bottom). A module's floor is that of its top-level package under lerobot_dextac.
Imports inside functions count too: a lazy import is still a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "lerobot_dextac"
FLOORS: list[set[str]] = [
    # shared types and helpers
    {"features", "hand_state", "marker_log", "servo", "seed_ranges", "extras", "task_settings", "cli_args"},
    {"tactile"},  # the BioTip equations, sim and real alike
    {"sim"},  # the MuJoCo hand, sensors and syringes
    {"controller"},  # the tactile controller: action -> joint targets
    {"rollouts", "datasets"},  # episodes through the controller on the sim; dataset formats and tools
    {"lerobot_compat"},  # the one quarantine of reaches into LeRobot's internals
    {"policies"},
    {"robots"},
    {"teleoperators"},  # the kinesthetic teleoperator reads the robot's hand
    {"envs"},
    {"recording"},  # recording demonstrations with the robot and teleoperator into datasets
    {"experiments", "bench"},
    {"scripts", "_register", "__init__"},  # the CLIs and the registration LeRobot's discovery imports
]
FLOOR = {name: i for i, names in enumerate(FLOORS) for name in names}


def _module_name(path: Path, package: Path = PACKAGE) -> str:
    rel = path.relative_to(package.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, package_dir: Path = PACKAGE) -> set[str]:
    """lerobot_dextac modules this file imports (relative imports resolved)."""
    module = _module_name(path, package_dir)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "lerobot_dextac":  # from lerobot_dextac import servo: the module servo
                found.update(f"{target}.{a.name}" for a in node.names)
            else:
                found.add(target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {t for t in found if t == "lerobot_dextac" or t.startswith("lerobot_dextac.")}


def _floor(module: str) -> int:
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else "__init__"
    if top not in FLOOR:
        raise AssertionError(f"{module}: its package {top!r} has no floor in tests/test_layers.py; give it one")
    return FLOOR[top]


def upward_imports(package_dir: Path = PACKAGE) -> list[str]:
    upward = []
    for path in sorted(package_dir.rglob("*.py")):
        module = _module_name(path, package_dir)
        for target in sorted(_imports(path, package_dir)):
            if _floor(target) > _floor(module):
                upward.append(f"{module} (floor {_floor(module)}) imports {target} (floor {_floor(target)})")
    return upward


def test_every_import_points_down():
    upward = upward_imports()
    assert upward == [], "\n".join(upward)


def test_the_checker_sees_upward_imports(tmp_path):
    """The rule can fail: a sim module importing the controller, absolutely, relatively or lazily, is reported."""
    sim = tmp_path / "lerobot_dextac" / "sim"
    sim.mkdir(parents=True)
    (sim / "bad.py").write_text(
        "from lerobot_dextac.features import FINGERS\n"  # down: fine
        "from ..controller import tactile_controller\n"
        "def later():\n    import lerobot_dextac.robots.gex_dextac.backend\n"
    )
    found = upward_imports(tmp_path / "lerobot_dextac")
    assert found == ["lerobot_dextac.sim.bad (floor 2) imports lerobot_dextac.controller (floor 3)",
                     "lerobot_dextac.sim.bad (floor 2) imports lerobot_dextac.robots.gex_dextac.backend (floor 7)"]
