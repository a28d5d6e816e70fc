"""Who answers a chain cell: the log's teacher, at the cell's own state.

A log collected with the scripted teacher (and its simulated noise, mistakes and abstentions): that teacher,
seeded as the cell's online run seeds it and asked at every step as ``collect`` asks it, so a physics-backed chain
is its online run (``tests/test_chain.py``).

A log relabelled from a person (``sparq-replay relabel``): the person saw only the log's states. Where a cell's
state is one of them — the same episode, the cube where it lay at a step the person was shown (every first attempt
of an episode is; a later one is where the cell's cube did not move from it) — the answer is the person's at that
step (an abstention stays one). Elsewhere the teacher model measured from the same answers answers (the
``teacher_model`` that ``relabel`` records, ``label.teacher``: its noise, mistakes and abstentions about the cube's
true centre), seeded by the cell. Each cell counts the labels it received from each (:attr:`ChainTeachers.counts`),
and its row says them: a replay on a relabelled log is an estimate of a replay under a person *and* a model of
that person where the log is silent.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from sparq_replay.config import OracleConfig, from_dict
from sparq_replay.log.reader import LogError
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.sim.oracle import GroundTruth, Oracle, build_oracle

PERSON, MODEL = "person", "teacher_model"


def is_human(log: ReplayLog) -> bool:
    return log.run.manifest.source.get("teacher") == "human"


class ChainTeachers:
    """Each cell's teacher of one chain walk, and the labels each cell received from the person and the model."""

    def __init__(self, specs: Sequence[CellSpec], log: ReplayLog) -> None:
        self.log, self.human = log, is_human(log)
        config = log.config.oracle
        if self.human:
            source = log.run.manifest.source
            if "teacher_model" not in source:
                raise LogError(f"{log.run.path} was relabelled by an older sparq-replay: its manifest has no teacher "
                               "model for the states the person did not see (run sparq-replay relabel again)")
            config = from_dict(OracleConfig, source["teacher_model"], "teacher_model")
            self.seen = self._seen(source["asked"])
        self.teachers: list[Oracle] = [build_oracle(config, s.seed) for s in specs]
        self.last = [MODEL] * len(specs)
        self.counts = [{PERSON: 0, MODEL: 0} for _ in specs]

    def _seen(self, asked: Sequence[Sequence[int]]) -> dict[int, list[int]]:
        """The steps the person was shown, by episode."""
        out: dict[int, list[int]] = defaultdict(list)
        for first, last in asked:
            for i in range(int(first), min(int(last), self.log.steps - 1) + 1):
                out[int(self.log.episode[i])].append(i)
        return out

    def person_step(self, episode: int, attempt: int, cube: tuple[float, float, float]) -> int | None:
        """The logged step the person was shown whose state the cell's is (its attempt's step first), or None."""
        here = [i for i in self.seen.get(episode, ()) if tuple(self.log.cube_pose[i]) == cube]  # exactly: unmoved
        if not here:
            return None
        same = [i for i in here if int(self.log.t[i]) == attempt]
        return (same or here)[0]

    def answer(self, k: int, episode: int, attempt: int, cube: tuple[float, float, float]) -> np.ndarray | None:
        """Cell ``k``'s teacher's answer at its state (None: it abstains)."""
        step = self.person_step(episode, attempt, cube) if self.human else None
        if step is not None:
            self.last[k] = PERSON
            return None if self.log.abstained[step] else self.log.oracle.action[step].astype(np.float32)
        self.last[k] = MODEL
        raw = self.teachers[k].answer(GroundTruth(cube[:2]))
        return None if raw is None else np.asarray(raw, dtype=np.float32)

    def queried(self, k: int) -> None:
        """Cell ``k`` asked: its label (or abstention) came from where its last answer did."""
        self.counts[k][self.last[k]] += 1

    def row_fields(self, k: int) -> dict[str, int]:
        """What cell ``k``'s row says of its labels' sources (nothing for a scripted teacher's log)."""
        if not self.human:
            return {}
        return {"labels_from_person": self.counts[k][PERSON], "labels_from_teacher_model": self.counts[k][MODEL]}
