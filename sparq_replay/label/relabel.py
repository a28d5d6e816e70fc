"""A dense log whose teacher is a person: each answer simulated from its logged state, as if given online.

An attempt is a function of its pre-attempt state and its action only (``tests/test_state.py``), so the teacher
branch of step i under a person's answer a is ``env.attempt_from(state_i, as_executed(a))``, exactly what
``collect`` would have logged had that teacher been asked there. Steps without an answer that counts are the
teacher abstaining (``oracle_abstained``; the replay's gate already treats a query there as spent without a label).
The learner branch, the states and every executed-branch column stay as they are, which is right only if the
log's executed branch never was the teacher's: a log whose teacher ran somewhere (any queried step) would have
gone on from other states under another teacher, so it is refused. The new run's manifest names its source log
and answer table by digest (``source``).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from sparq_replay.label.answers import Answer, answers_digest, read_answers
from sparq_replay.label.teacher import teacher_measures
from sparq_replay.log.integrity import digest, write_recorded
from sparq_replay.log.lock import locked, run_lock
from sparq_replay.log.manifest import MANIFEST, Manifest
from sparq_replay.log.reader import LogError
from sparq_replay.log.schema import TABLES
from sparq_replay.online.step_log import branch_columns
from sparq_replay.replay.stream import ReplayLog, load_replay_log
from sparq_replay.sim.env import as_executed
from sparq_replay.sim.tasks import TaskEnv, make_env, resolve_task, states_whole

ORACLE_COLUMNS = ("oracle_abstained", *branch_columns("oracle", None, None))


def teacher_columns(env: TaskEnv, log: Any, answers: dict[int, Answer]) -> dict[str, list[Any]]:
    """The teacher branch's columns at every step under ``answers`` (absent or abstained: no answer)."""
    out: dict[str, list[Any]] = {c: [] for c in ORACLE_COLUMNS}
    for i in range(log.steps):
        a = answers.get(i)
        if a is None or a.abstained:
            cols = {"oracle_abstained": True, **branch_columns("oracle", None, None)}
        else:
            action = np.array([a.ax, a.ay], dtype=np.float32)  # as the page's answer would be stored and executed
            cols = {"oracle_abstained": False,
                    **branch_columns("oracle", action, env.attempt_from(log.state(i), as_executed(action)))}
        for k, v in cols.items():
            out[k].append(v)
    return out


def relabel(log_dir: Path, out_dir: Path, answers_from: Path | None = None) -> Manifest:
    """Write ``out_dir``: the log at ``log_dir`` with its teacher branch the answers of ``answers_from`` (default:
    the log's own ``human/answers``). Refuses an existing ``out_dir``, a log without states, a log whose teacher
    was executed anywhere, and a log without answers."""
    log_dir, out_dir = Path(log_dir), Path(out_dir)
    source = Path(answers_from or log_dir)
    if out_dir.exists():
        raise LogError(f"{out_dir} exists; relabel never writes over a folder (choose another `out`)")
    log = load_replay_log(log_dir)
    if not states_whole(resolve_task(log.config.env.task)):
        raise LogError(f"{log_dir} is a log of task {log.config.env.task!r}, whose logged states are not whole: "
                       "relabel cannot simulate the person's answers from them")
    steps = _relabelable_steps(log, log_dir)
    answers = read_answers(source)
    if not answers:
        raise LogError(f"{source} has no answers (sparq-replay label `log` {source} collects them)")
    if max(answers) >= log.steps:
        raise LogError(f"{source}'s answers reach step {max(answers)}, past the log's {log.steps} steps")
    env = make_env(log.config.env, log.config.learner.gamma)
    try:
        teacher = teacher_columns(env, log, answers)
    finally:
        env.close()
    tables = _relabelled_tables(log, steps, teacher, out_dir.name)
    model = teacher_measures(answers, log.cube_pose, np.array([bool(v) for v in teacher["oracle_success"]])).oracle
    m = log.run.manifest
    manifest = dataclasses.replace(
        m, run_id=out_dir.name, files={}, rows={},
        source={"log": m.run_id, "log_manifest_blake2b": digest((log_dir / MANIFEST).read_bytes()),
                "answers": str(source.resolve()), "answers_blake2b": answers_digest(source),
                "answered": sum(not a.abstained for a in answers.values()),
                "abstained": sum(a.abstained for a in answers.values()), "teacher": "human",
                # What the chain replay needs where a cell's state is not one the person saw: the steps the person
                # was shown (answered or abstained), as [first, last] ranges, and the teacher model of the answers.
                "asked": step_ranges(sorted(answers)), "teacher_model": dataclasses.asdict(model)})
    _write_run(out_dir, tables, manifest)
    return manifest


def step_ranges(steps: list[int]) -> list[list[int]]:
    """Sorted steps as inclusive [first, last] ranges (a labelling session's are runs of consecutive steps)."""
    out: list[list[int]] = []
    for i in steps:
        if out and i == out[-1][1] + 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return out


def _relabelable_steps(log: ReplayLog, log_dir: Path) -> pa.Table:
    """The log's steps, in order, if a teacher can be simulated on them and none was executed."""
    if not log.has_state:
        raise LogError(f"{log_dir} is a version-1 log without the pre-attempt state; its teacher cannot be simulated")
    steps = log.run.read("steps").sort_by("step")
    queried = int(np.asarray(steps.column("queried").to_numpy(zero_copy_only=False), dtype=bool).sum())
    if queried:
        raise LogError(f"{log_dir} executed its teacher at {queried} steps; relabel needs a log whose executed branch "
                       "is always the learner's (a no_oracle log), since another teacher would have changed what "
                       "followed those steps")
    return steps


def _relabelled_tables(log: ReplayLog, steps: pa.Table, teacher: dict[str, Any], run_id: str) -> dict[str, pa.Table]:
    """The log's tables under the new run id, the steps' teacher columns replaced by ``teacher``."""
    tables = {name: log.run.read(name) for name in TABLES}
    tables["steps"] = steps
    for name, table in tables.items():
        if "run_id" in table.column_names:
            tables[name] = table.set_column(table.column_names.index("run_id"), "run_id",
                                            pa.array([run_id] * table.num_rows, pa.string()))
    for col, values in teacher.items():
        field = TABLES["steps"].field(col)
        i = tables["steps"].column_names.index(col)
        tables["steps"] = tables["steps"].set_column(i, field, pa.array(values, field.type))
    return tables


def _write_run(out_dir: Path, tables: dict[str, pa.Table], manifest: Manifest) -> None:
    """The run folder, written in a staging folder under the run's lock and renamed into place whole."""
    staging = out_dir.parent / f".{out_dir.name}.relabel"
    with locked(run_lock(out_dir.parent, manifest.run_id), f"run {manifest.run_id}"):
        shutil.rmtree(staging, ignore_errors=True)
        for name, table in tables.items():
            rel = f"{name}/part-0000.parquet"
            (staging / name).mkdir(parents=True)
            manifest.files[rel] = write_recorded(staging / rel, table.cast(TABLES[name])).to_dict()
            manifest.rows[name] = table.num_rows
        manifest.save(staging)
        staging.rename(out_dir)
