"""Optuna behind one small adapter: a study in a folder's journal file, its trials named by their numbers, and
nothing of Optuna's but its public API (``Study.ask``/``tell``/``enqueue_trial``/``get_trials`` and the storage's
documented methods). The rest of ``tune/`` speaks of trial numbers and never holds an Optuna trial.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from sparq_replay.rows import Scalar
from sparq_replay.tune.space import Param, ParamKind

JOURNAL = "study.journal"


def quiet() -> None:
    """Optuna's info lines and experimental-feature warnings off (the commands print their own progress)."""
    optuna.logging.set_verbosity(logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message=".*QMCSampler.*")


def sampler(name: str, seed: int) -> optuna.samplers.BaseSampler:
    """The seeded sampler: scrambled Sobol points (``qmc``: quasi-random, every candidate known before any is
    scored, spread evenly), TPE (``tpe``: adaptive, asks in batches) or plain random."""
    if name == "qmc":
        return optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=seed)
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=8)
    return optuna.samplers.RandomSampler(seed=seed)


def storage(folder: Path) -> optuna.storages.BaseStorage:
    """The journal file of a study folder (Optuna's own storage: resumable, appended to)."""
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(str(Path(folder) / JOURNAL)))


def distributions(space: Sequence[Param]) -> dict[str, optuna.distributions.BaseDistribution]:
    """Optuna's distribution of each searched setting (a fixed one is a single-choice categorical)."""
    out: dict[str, optuna.distributions.BaseDistribution] = {}
    for p in space:
        if p.kind is ParamKind.INT:
            out[p.name] = optuna.distributions.IntDistribution(int(p.low), int(p.high), log=p.log)
        elif p.kind is ParamKind.FLOAT:
            out[p.name] = optuna.distributions.FloatDistribution(p.low, p.high, log=p.log)
        else:
            out[p.name] = optuna.distributions.CategoricalDistribution(p.choices)
    return out


class Study:
    """One maximising Optuna study of a journal, created or loaded; its trials are named by their numbers."""

    def __init__(self, store: optuna.storages.BaseStorage, name: str,
                 proposer: optuna.samplers.BaseSampler | None = None) -> None:
        self.storage = store
        self.study = optuna.create_study(study_name=name, storage=store, sampler=proposer, direction="maximize",
                                         load_if_exists=True)
        self.study_id = store.get_study_id_from_name(name)

    def trials(self) -> list[FrozenTrial]:
        """Every trial so far, in the order asked."""
        return self.study.get_trials(deepcopy=False)

    def trial(self, number: int) -> FrozenTrial:
        return self.storage.get_trial(self._id_of(number))

    def running(self) -> list[int]:
        """The trials asked and not told (a killed study's, to score again)."""
        return [t.number for t in self.trials() if t.state == TrialState.RUNNING]

    def pruned(self) -> list[FrozenTrial]:
        return [t for t in self.trials() if t.state == TrialState.PRUNED]

    def ask(self, distributions: dict[str, optuna.distributions.BaseDistribution]) -> int:
        """A new trial's number, its parameters drawn by the sampler."""
        return self.study.ask(distributions).number

    def ask_for(self, params: dict[str, Any], attrs: dict[str, Any]) -> None:
        """A new trial of the given parameters and user attributes."""
        self.study.enqueue_trial(params, user_attrs=attrs)
        self.study.ask()

    def params(self, number: int) -> dict[str, Scalar]:
        return dict(self.trial(number).params)

    def tell(self, number: int, value: float) -> None:
        self.study.tell(number, value)

    def prune(self, number: int) -> None:
        self.study.tell(number, state=TrialState.PRUNED)

    def report(self, number: int, step: int, value: float) -> None:
        """An intermediate value at ``step`` (what the pruning read), once per step."""
        self.storage.set_trial_intermediate_value(self._id_of(number), step, float(value))

    def set_attr(self, number: int, key: str, value: Any) -> None:
        self.storage.set_trial_user_attr(self._id_of(number), key, value)

    def best(self) -> FrozenTrial:
        return self.study.best_trial

    @staticmethod
    def is_pruned(trial: FrozenTrial) -> bool:
        return trial.state == TrialState.PRUNED

    @staticmethod
    def is_running(trial: FrozenTrial) -> bool:
        return trial.state == TrialState.RUNNING

    def _id_of(self, number: int) -> int:
        return self.storage.get_trial_id_from_study_id_trial_number(self.study_id, number)
