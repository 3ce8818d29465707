"""The package's imports point one way: base -> config -> station -> {perception, grasp,
localization} -> pose_selection -> handover -> apps -> experiments -> cli.

Every import statement of every module is read with `ast`, function-level ones included, so
a lazy import cannot hide a back edge.
"""

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = "handover_drake"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

BASE = {PACKAGE, f"{PACKAGE}.errors", f"{PACKAGE}.cache", f"{PACKAGE}.objects"}
"""Modules every layer may import."""
LAYERS = [
    ["station"],
    ["perception", "grasp", "localization"],
    ["pose_selection"],
    ["handover"],
    ["apps"],
    ["experiments"],
    ["cli"],
]
"""Subpackages from the bottom up; a layer's packages do not import each other."""
CONFIG_RANK = 1
"""The rank of the config modules (`<package>.config` and `scenario`), between base and the
station: light dataclasses every stage may import."""
CONFIG_THIRD_PARTY = {"pydrake.common.yaml", "pydrake.multibody.plant"}
"""What a config module may import besides the standard library and other config modules
(the YAML loader and Drake's MultibodyPlantConfig)."""


def _is_config(module: str) -> bool:
    parts = module.split(".")
    return module == f"{PACKAGE}.scenario" or (len(parts) == 3 and parts[2] == "config")


def rank(module: str) -> tuple[int, str]:
    """(rank, group) of a package module; groups split a layer into its packages."""
    if module in BASE:
        return 0, "base"
    if _is_config(module):
        return CONFIG_RANK, "config"
    package = module.split(".")[1]
    for i, layer in enumerate(LAYERS):
        if package in layer:
            return CONFIG_RANK + 1 + i, package
    raise ValueError(f"{module} is in no layer: add its package to LAYERS")


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(module: str, source: str, is_package: bool, known: set[str]) -> list[tuple]:
    """(line, imported module, third-party name or None) of every import in `source`.

    A `from a import b` names the module a.b when that is a module of the package."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_package else module.split(".")[:-1]
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                for alias in node.names
            ]
        else:
            continue
        for name in names:
            found.append((node.lineno, name))
    return found


def violations(sources: dict[str, tuple[str, bool]]) -> list[str]:
    """Every import against the order, for modules {name: (source, is_package)}."""
    known = set(sources)
    problems = []
    for module, (source, is_package) in sorted(sources.items()):
        try:
            own, group = rank(module)
        except ValueError as error:
            problems.append(str(error))
            continue
        for line, name in imports(module, source, is_package, known):
            where = f"{module}:{line} imports {name}"
            if name.split(".")[0] != PACKAGE:
                top = name.split(".")[0]
                if (_is_config(module) and top not in sys.stdlib_module_names
                        and not any(name.startswith(allowed) for allowed in CONFIG_THIRD_PARTY)):
                    problems.append(f"{where}: a config module imports no heavy package")
                continue
            their, their_group = rank(name)
            if their > own:
                problems.append(f"{where}: a lower layer imports a higher one")
            elif their == own and their_group != group:
                problems.append(f"{where}: packages of one layer do not import each other")
            elif is_package and module != PACKAGE and name not in BASE and name != module:
                problems.append(f"{where}: a package's __init__ imports nothing of the package")
    return problems


def package_sources(root: Path = ROOT) -> dict[str, tuple[str, bool]]:
    return {
        module_name(path, root): (path.read_text(), path.name == "__init__.py")
        for path in sorted(root.rglob("*.py"))
    }


def test_the_package_imports_point_one_way():
    sources = package_sources()
    assert f"{PACKAGE}.pose_selection.engine" in sources
    assert violations(sources) == []


def _case(**modules: str) -> dict[str, tuple[str, bool]]:
    """Synthetic modules: keyword = module path with "__" for dots."""
    return {f"{PACKAGE}.{k.replace('__', '.')}": (v, False) for k, v in modules.items()}


@pytest.mark.parametrize(
    ("modules", "message"),
    [
        (_case(station__builder="from handover_drake.handover.supervisor import Plan\n",
               handover__supervisor=""),
         "station.builder:1 imports handover_drake.handover.supervisor: a lower layer"),
        (_case(station__hands="def f():\n    from handover_drake.perception import x\n",
               perception__x=""),
         "station.hands:2 imports handover_drake.perception.x: a lower layer"),
        (_case(perception__systems="import handover_drake.grasp.tactile\n", grasp__tactile=""),
         "perception.systems:1 imports handover_drake.grasp.tactile: packages of one layer"),
        (_case(scenario="from handover_drake.pose_selection.system import PoseSelector\n",
               pose_selection__system=""),
         "scenario:1 imports handover_drake.pose_selection.system: a lower layer"),
        (_case(grasp__config="import open3d\n"),
         "grasp.config:1 imports open3d: a config module imports no heavy package"),
        (_case(pose_selection__engine="from . import system\n", pose_selection__system="",
               pose_selection__results="from ..handover import pipeline\n",
               handover__pipeline=""),
         "pose_selection.results:1 imports handover_drake.handover.pipeline: a lower layer"),
        (_case(gizmo="import numpy\n"), "handover_drake.gizmo is in no layer"),
    ],
    ids=["back-edge", "function-level", "same-layer", "scenario", "heavy-config", "relative",
         "unplaced"],
)
def test_a_violation_is_found(modules, message):
    found = violations(modules)
    assert len(found) == 1 and message in found[0], found


def test_allowed_imports_pass():
    modules = _case(
        station__builder="from handover_drake.scenario import Scenario\n"
                         "from handover_drake.objects import load_object\n",
        scenario="import dataclasses\nfrom pydrake.multibody.plant import MultibodyPlantConfig\n"
                 "from handover_drake.grasp.config import GraspStabilizerConfig\n",
        grasp__config="import math\n",
        grasp__wiring="from handover_drake.station.builder import Station\nimport numpy\n",
        cli__run="def run():\n    from handover_drake.handover.pipeline import run_handover\n",
        handover__pipeline="",
    )
    assert violations(modules) == []


def test_a_package_init_that_imports_its_modules_is_refused():
    modules = {f"{PACKAGE}.localization": ("from handover_drake.localization import mupf\n", True),
               f"{PACKAGE}.localization.mupf": ("", False)}
    found = violations(modules)
    assert len(found) == 1 and "__init__ imports nothing" in found[0], found
