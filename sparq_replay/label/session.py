"""One person's labelling session over a dense log: which steps are asked, the next one, progress, answers.

The asked steps are fixed when the session first opens (``human/session.json``): every step, every k-th, or a
sorted sample of N drawn with an explicit seed. The next question is the first asked step without an answer that
counts, so a reopened session continues where the person stopped. Every request is checked here, and refused with
a :class:`Refused` that carries the HTTP status the page gets; a refused request changes nothing.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from sparq_replay.errors import InputError, SparqError
from sparq_replay.label.answers import AnswerTable, save_session
from sparq_replay.label.picture import PICTURED, Picture, Renderer
from sparq_replay.log.reader import LogError
from sparq_replay.replay.stream import ReplayLog, load_replay_log
from sparq_replay.rows import JsonObject, Row
from sparq_replay.sim.task import X_MAX, X_MIN, Y_MAX, Y_MIN, to_normalised


class Refused(SparqError):
    """A request the session refuses: ``status`` is its HTTP status, the message says why in one line."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def asked_steps(steps: int, every: int = 1, sample: int = 0, seed: int = 0) -> list[int]:
    """The steps a session asks: a sorted sample of ``sample`` (seeded), else every ``every``-th from 0."""
    if every < 1 or sample < 0:
        raise InputError(f"`every` must be >= 1 and `sample` >= 0, got {every} and {sample}")
    if sample:
        if sample > steps:
            raise InputError(f"`sample` {sample} is more than the log's {steps} steps")
        return sorted(int(s) for s in np.random.default_rng(seed).choice(steps, size=sample, replace=False))
    return list(range(0, steps, every))


@dataclass
class Progress:
    answered: int
    """Asked steps with an answer that counts (a click or a skip)."""
    asked: int
    per_minute: float
    seconds_left: float
    clicked: int = 0
    """Of the answered, those with a click."""
    skipped: int = 0
    """Of the answered, those skipped ("I cannot tell")."""
    undone: int = 0
    """Undos so far (each reopened a question)."""

    def as_dict(self) -> JsonObject:
        return self.__dict__.copy()


class LabelSession:
    """The run's answer table, the asked steps and the picture renderer (PyBullet is not thread-safe: one lock)."""

    def __init__(self, run_dir: Path, every: int = 1, sample: int = 0, seed: int = 0, who: str = "",
                 picture: Picture | None = None) -> None:
        self.run_dir = Path(run_dir)
        self.log: ReplayLog = load_replay_log(self.run_dir)
        if not self.log.has_state:
            raise LogError(f"{run_dir} is a version-1 log without the pre-attempt state; no picture can be drawn")
        if self.log.config.env.task not in PICTURED:
            raise LogError(f"{run_dir} is a log of task {self.log.config.env.task!r}; the labelling page draws the "
                           f"scenes of tasks {', '.join(PICTURED)} only, not yet this task's")
        asked = asked_steps(self.log.steps, every, sample, seed)
        session = save_session(self.run_dir, {"every": every, "sample": sample, "seed": seed, "asked": asked,
                                              "log": self.log.run.manifest.run_id})
        self.asked: list[int] = session["asked"]
        self._asked = set(self.asked)
        self.table = AnswerTable(self.run_dir)
        self.who = who
        self.renderer = Renderer(picture, self.log.config.env.task)
        self.picture = self.renderer.picture
        self._lock = threading.Lock()

    # -- what the page asks --------------------------------------------------------------------------------
    def progress(self) -> Progress:
        live = [a for s, a in self.table.effective().items() if s in self._asked]
        spent = sum(a.seconds for a in live if not math.isnan(a.seconds))
        per_minute = 60.0 * len(live) / spent if spent > 0 else float("nan")
        left = len(self.asked) - len(live)
        skipped = sum(a.abstained for a in live)
        undone = sum(r["kind"] == "undo" for r in self.table.rows)
        return Progress(len(live), len(self.asked), per_minute, left * spent / len(live) if live else float("nan"),
                        len(live) - skipped, skipped, undone)

    def next_step(self) -> int | None:
        done = self.table.effective()
        return next((s for s in self.asked if s not in done), None)

    def question(self) -> JsonObject:
        """The next question and the progress line's numbers (``step`` None: every asked step is answered)."""
        step = self.next_step()
        body: dict[str, Any] = {"step": step, "size": self.picture.size, **self.progress().as_dict()}
        if step is not None:
            body["index"] = self.asked.index(step)
            body["first_attempt"] = int(self.log.t[step]) == 0
        return body

    def png(self, step: int) -> bytes:
        self._check_asked(step)
        with self._lock:
            return self.renderer.png(self.log.state(step))

    # -- what the page answers -----------------------------------------------------------------------------
    def answer(self, step: int, col: float, row: float, seconds: float) -> Row:
        """A click at (col, row) of the picture of ``step``: stored in normalised units and metres."""
        self._check_open(step)
        if not (self.picture.inside(col, row)):
            raise Refused(422, f"the click ({col:g}, {row:g}) is outside the {self.picture.size}-pixel picture")
        x, y = self.picture.to_world(col, row)
        if not (X_MIN <= x <= X_MAX and Y_MIN <= y <= Y_MAX):
            raise Refused(422, f"the click maps to ({x:.3f}, {y:.3f}) m, outside the workspace")
        a = to_normalised(x, y)
        return self._append({"step": step, "kind": "answer", "abstained": False, "ax": float(a[0]),
                             "ay": float(a[1]), "x_m": x, "y_m": y, "col": col, "row": row, "seconds": seconds})

    def abstain(self, step: int, seconds: float) -> Row:
        """"I cannot tell": an abstention, which the replay's gate reads as a teacher that gave no answer."""
        self._check_open(step)
        return self._append({"step": step, "kind": "abstain", "abstained": True, "seconds": seconds})

    def undo(self) -> JsonObject:
        """Withdraw the latest answer that counts; its step is asked again next."""
        step = self.table.last_answered()
        if step is None:
            raise Refused(409, "nothing to undo")
        reply = self._append({"step": step, "kind": "undo", "abstained": False})
        return {**reply, "reopened": step, "question": self.asked.index(step) + 1}

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> LabelSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- checks --------------------------------------------------------------------------------------------
    def _check_asked(self, step: int) -> None:
        if step not in self._asked:
            raise Refused(404, f"step {step} is not one this session asks")

    def _check_open(self, step: int) -> None:
        self._check_asked(step)
        if step in self.table.effective():
            raise Refused(409, f"step {step} is answered already (undo it first)")

    def _append(self, row: dict[str, Any]) -> dict[str, Any]:
        if row.get("seconds") is not None and not (0 <= row["seconds"] < 86_400):
            raise Refused(422, f"seconds must be in [0, 86400), got {row['seconds']}")
        with self._lock:
            written = self.table.append({**row, "who": self.who, "time": datetime.now(UTC).isoformat()})
        return {"seq": written["seq"], "step": written["step"], "kind": written["kind"]}
