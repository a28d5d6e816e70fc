"""The house's floors: every import of the package points down (or stays inside its own package), and no module
imports another's private name. Walks the source with ``ast``, so a lazy import inside a function counts too."""

from __future__ import annotations

import ast
import re
from collections.abc import Callable
from pathlib import Path

import pytest

import sparq_replay

ROOT = Path(sparq_replay.__file__).parent

#: Floor of each wing (a folder) or loose module, lowest first. An import may reach a lower floor, or stay within
#: its own wing; never a floor above, and never a sibling on the same floor (explain and validate share nothing but
#: what sits below them). ``docs/architecture.md`` draws the same floors for a newcomer.
FLOORS: dict[str, int] = {
    "errors": 0, "rows": 0,
    "config": 1, "faults": 1, "numerics": 1,
    "stats": 2, "log": 2, "querying": 2, "sim": 2, "cluster": 2,
    "learners": 3, "attempts": 3,
    "replay": 4,
    "online": 5, "db": 5,
    "report": 6,
    "validate": 7, "explain": 7, "label": 7, "tune": 7,
    "sparq_replay": 8,  # the public surface (``__init__``): it re-exports from below, lazily
    "cli": 9, "__main__": 10,
}
#: The wings: every sub-package of the package. A new folder needs a floor here and a line in docs/architecture.md.
WINGS = {"stats", "log", "querying", "sim", "cluster", "learners", "attempts", "replay", "online", "report", "validate",
         "explain", "label", "tune", "cli"}
#: Loose modules at the top of the package, each with a reason to stand alone.
LOOSE = {"errors", "rows", "config", "faults", "numerics", "db", "__init__", "__main__"}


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
    """The check itself, on a probe posing as ``sparq_replay.log.probe`` (floor 2) and as explain (floor 7)."""
    probe = tmp_path / "probe.py"
    probe.write_text("from sparq_replay.replay.frontier import FrontierPlan\nfrom sparq_replay.log.atomic import _x\n"
                     "from sparq_replay.validate.plan import ValidationPlan\nfrom sparq_replay.config import safe_name\n")
    as_log = _violations(probe, "sparq_replay.log.probe")
    assert len(as_log) == 3 and "private sparq_replay.log.atomic._x" in as_log[1]  # up, private, up
    as_explain = _violations(probe, "sparq_replay.explain.probe")
    assert len(as_explain) == 2 and "validate.plan (floor 7) from floor 7" in as_explain[1]  # private, sideways


def test_the_package_is_in_wings():
    """Every folder is a wing with a docstring saying what it owns, and nothing else stands loose at the top."""
    folders = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders == WINGS, f"folders {sorted(folders ^ WINGS)} are not the wings of WINGS"
    loose = {p.stem for p in ROOT.glob("*.py")}
    assert loose == LOOSE, f"loose modules {sorted(loose - LOOSE)}: move them into a wing"
    for wing in WINGS:
        doc = ast.get_docstring(ast.parse((ROOT / wing / "__init__.py").read_text()))
        assert doc and len(doc) > 80, f"{wing}/__init__.py needs a docstring saying what the wing owns"


def _graph(key: Callable[[str], str]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in SOURCES:
        me = _module_of(path)
        for target, name, _ in _imports(path):
            if target == "sparq_replay" and name in FLOORS:
                target = f"sparq_replay.{name}"
            graph.setdefault(key(me), set()).add(key(target))
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` (nodes in order), or [] if it has none (a depth-first walk)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt == node:
                continue
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def test_no_circle_between_wings():
    assert _cycle(_graph(_unit)) == []


def test_no_circle_between_the_files_of_a_wing():
    """Inside a wing imports are free of the floors, but not circular: each file's imports form no loop (a lazy
    import inside a function counts too)."""
    graph = _graph(lambda m: m)
    for wing in WINGS:
        inside = {m: {t for t in ts if _unit(t) == wing} for m, ts in graph.items() if _unit(m) == wing}
        assert _cycle(inside) == [], f"a circle inside {wing}/"


def test_the_cycle_finder_finds_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) == []


COMMAND_LINES = 40
MODULE_LINES = 450


def test_no_command_function_is_over_40_lines():
    long = []
    for path in (ROOT / "cli").glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and any("command" in ast.unparse(d) for d in node.decorator_list):
                lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if lines > COMMAND_LINES:
                    long.append(f"{path.name}:{node.name} ({lines} lines)")
    assert not long, "command functions over 40 lines: " + ", ".join(long)


def test_no_module_over_450_lines_without_a_reason():
    """A long module says why in its docstring (the words 'long because')."""
    long = []
    for path in SOURCES:
        text = path.read_text()
        doc = ast.get_docstring(ast.parse(text)) or ""
        if len(text.splitlines()) > MODULE_LINES and "long because" not in doc:
            long.append(f"{path.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    assert not long, "modules over 450 lines without a reason: " + ", ".join(long)


#: The only public functions that return ``dict[str, Any]``: what they hold is another library's objects. A row
#: of a table is a ``Row`` and a JSON record a ``JsonObject`` (``sparq_replay/rows.py``); a result read field by
#: field is a frozen dataclass or a ``TypedDict``.
ANY_DICTS = {
    "sparq_replay.learners.gated_sac.sac_kwargs": "keyword arguments of stable-baselines3's SAC (classes, callables)",
    "sparq_replay.online.checkpoint.capture_rng": "numpy's, torch's and Python's RNG states, as each library gives them",
    "sparq_replay.config.fields_of": "a settings dataclass's fields as keyword arguments of the plan that extends it",
}

#: Rows and JSON records that leave their wing, each with why a record is what it is there.
BOUNDARY_RECORDS = {
    "sparq_replay.config.to_dict": "a config as its TOML/JSON table",
    "sparq_replay.online.step_log.branch_columns": "Arrow columns of the steps table",
    "sparq_replay.online.runs.online_evals": "an online run's evals table, as its rows",
    "sparq_replay.replay.frontier.read_record": "a frontier folder's JSON record, as read from disk",
}
RECORD_TYPES = ("dict[str, Any]", "Row", "JsonObject", "dict[str, Scalar]")


def _record_returns() -> dict[str, str]:
    """'module.function' -> its return annotation, for every function that returns a dict of strings (to Any, or
    a row or a JSON record; or a list or mapping of them)."""
    out = {}
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns is not None:
                annotation = ast.unparse(node.returns)
                if any(re.search(rf"\b{re.escape(t)}(?![\w\[])", annotation) for t in RECORD_TYPES):
                    out[f"{_module_of(path)}.{node.name}"] = annotation
    return out


def test_no_record_is_returned_across_a_wing():
    """A result that leaves its wing is a type a reader can follow (issue 42: verdicts read as ``v["decided"]``);
    rows and records stay at the Arrow/JSON boundary (:data:`BOUNDARY_RECORDS`, each with its reason)."""
    returns = _record_returns()
    crossing = set()
    for path in SOURCES:
        here = _unit(_module_of(path))
        for module, name, line in _imports(path):
            key = f"{module}.{name}"
            if key in returns and _unit(module) != here and key not in {*BOUNDARY_RECORDS, *ANY_DICTS}:
                crossing.add(f"{key} -> {returns[key]} (imported by {path.relative_to(ROOT)}:{line})")
    assert not crossing, "records returned across a wing: " + "; ".join(sorted(crossing))
    assert set(BOUNDARY_RECORDS) <= set(returns), "a boundary that no longer returns a record: drop it from the list"


def test_dict_of_any_is_returned_only_where_it_holds_another_librarys_objects():
    """Issue 50: at most five public functions return ``dict[str, Any]``; these are the ones, each with why."""
    public = {k: v for k, v in _record_returns().items() if "dict[str, Any]" in v and not k.split(".")[-1].startswith("_")}
    assert set(public) == set(ANY_DICTS), f"dict[str, Any] returned by {sorted(set(public) - set(ANY_DICTS))}"
    assert len(ANY_DICTS) <= 5


def test_the_record_scan_finds_the_functions_that_return_records():
    returns = _record_returns()
    assert returns["sparq_replay.config.to_dict"] == "JsonObject"
    assert returns["sparq_replay.online.step_log.step_row"] == "Row"
    assert "sparq_replay.tune.measure.tune_study" not in returns  # a StudyOutcome now
    assert "sparq_replay.validate.analysis.compare" not in returns  # its rows are ComparisonRow


FUNCTION_LINES = 50
#: Functions longer than :data:`FUNCTION_LINES` say why in their docstring ('long because').


def test_no_function_over_50_lines_without_a_reason():
    long = []
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if lines > FUNCTION_LINES and "long because" not in (ast.get_docstring(node) or "").lower():
                    long.append(f"{path.relative_to(ROOT)}:{node.name} ({lines} lines)")
    assert not long, "functions over 50 lines without a reason: " + ", ".join(long)
