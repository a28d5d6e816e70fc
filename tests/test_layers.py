"""The house's floors: every import of the package points down (or stays inside its own package), and no module
imports another's private name. Walks the source with ``ast``, so a lazy import inside a function counts too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import sparq_replay

ROOT = Path(sparq_replay.__file__).parent

#: Floor of each top-level module or sub-package, lowest first. An import may reach a lower floor, or stay within
#: its own package; never a floor above, and never a sibling on the same floor (explain and validate share
#: nothing but what sits below them).
FLOORS: dict[str, int] = {
    "sparq_replay": 0, "config": 0, "faults": 0, "stats": 0, "sequential": 0, "bars": 0, "metrics": 0, "pool": 0,
    "aggregate": 0,
    "log": 1, "querying": 1, "sim": 1,
    "oracle": 2, "evaluate": 2, "gated_sac": 2, "checkpoint": 2, "summary": 2, "export": 2, "report": 2,
    "cluster": 2, "cohorts": 2,
    "step_log": 3, "learners": 3,
    "collect": 4,
    "online": 5, "campaign": 5, "replay": 5,
    "validate": 6, "explain": 6, "online_frontier": 6, "label": 6,
    "db": 7, "paper": 8, "tables": 9, "charts": 9,
    "cli_support": 10, "cli_label": 11, "cli": 12, "__main__": 13,
}


def _unit(module: str) -> str:
    """'sparq_replay.replay.cell' -> 'replay'; 'sparq_replay' -> 'sparq_replay'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _module_of(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, str, int]]:
    """(module imported, name imported or '', line) for every import of the package in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "sparq_replay":
            out += [(node.module, a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, "", node.lineno) for a in node.names if a.name.split(".")[0] == "sparq_replay"]
    return out


SOURCES = sorted(p for p in ROOT.rglob("*.py") if "assets" not in p.parts)


def test_every_unit_has_a_floor():
    units = {_unit(_module_of(p)) for p in SOURCES}
    assert units <= set(FLOORS), f"give these a floor in FLOORS: {sorted(units - set(FLOORS))}"


def _violations(path: Path, me: str) -> list[str]:
    bad = []
    for target, name, line in _imports(path):
        if target == "sparq_replay" and name and not name.startswith("_") and name in FLOORS:
            target = f"sparq_replay.{name}"  # ``from sparq_replay import faults``: the module faults
        mine, theirs = _unit(me), _unit(target)
        if mine != theirs and FLOORS[theirs] >= FLOORS[mine]:
            bad.append(f"line {line}: {target} (floor {FLOORS[theirs]}) from floor {FLOORS[mine]}")
        if name.startswith("_") and target != me:
            bad.append(f"line {line}: private {target}.{name}")
    return bad


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down_and_take_no_private_name(path: Path):
    me = _module_of(path)
    bad = _violations(path, me)
    assert not bad, f"{me}: " + "; ".join(bad)


def test_the_walk_reports_upward_sideways_and_private_imports(tmp_path):
    """The check itself, on a probe posing as ``sparq_replay.log.probe`` (floor 1) and as explain (floor 5)."""
    probe = tmp_path / "probe.py"
    probe.write_text("from sparq_replay.replay.frontier import FrontierPlan\nfrom sparq_replay.log.atomic import _x\n"
                     "from sparq_replay.validate.plan import ValidationPlan\nfrom sparq_replay.config import safe_name\n")
    as_log = _violations(probe, "sparq_replay.log.probe")
    assert len(as_log) == 3 and "private sparq_replay.log.atomic._x" in as_log[1]  # up, private, up
    as_explain = _violations(probe, "sparq_replay.explain.probe")
    assert len(as_explain) == 2 and "validate.plan (floor 6) from floor 6" in as_explain[1]  # private, sideways
