"""What a tuning study asks: one policy at one budget on one log, a space, how many candidates, how they are
scored (replay cells, then online runs for the few), and how it prunes."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from sparq_replay.config import DEFAULT_EVAL_EPISODES, CampaignConfig, fields_of
from sparq_replay.errors import SparqError
from sparq_replay.querying.registry import require_online, resolve
from sparq_replay.querying.tuning import SPARQ_TUNINGS
from sparq_replay.replay.frontier import BUDGET_FREE, RESULTS_ROOT, validate_budgets
from sparq_replay.replay.stream import ReplayLog, resolve_log
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import BASELINE
from sparq_replay.stats.outcomes import Outcome
from sparq_replay.tune.space import Param, parse_space

SAMPLERS = ("qmc", "tpe", "random")
#: A study folder's record of what it asked (``TunePlan.settings``).
RECORD = "tune.json"
#: What a resumed study must share with the one in its folder (the rest may change: more candidates, another k).
COMPARED = ("log_run_id", "policy", "budget_pct", "space", "sampler", "seed", "replay_seeds", "eval_episodes",
            "sparq_tuning", "online_seeds", "outcome", "rungs", "pruner", "reduction", "screen", "replay")


class TuneError(SparqError):
    """A tuning study that cannot be run as asked."""


class Screen(StrEnum):
    """What scores the candidates before online runs confirm them: ``replay`` cells, or nothing (``none``: the
    first candidates asked go online unscreened)."""

    REPLAY = "replay"
    NONE = "none"

    @property
    def by_replay(self) -> bool:
        return self is Screen.REPLAY


class Pruner(StrEnum):
    """How online runs of the candidates are cut short: successive ``halving`` at the rungs (every candidate side
    by side), ``prior`` (the same quotas, one candidate at a time in the order of the replay calibrated online:
    ``tune.prior_halving``; needs the replay's screen) or ``none`` (every confirmed candidate runs to the end)."""

    HALVING = "halving"
    PRIOR = "prior"
    NONE = "none"

    @property
    def prunes(self) -> bool:
        return self is not Pruner.NONE


SCREENS = tuple(Screen)
PRUNERS = tuple(Pruner)
OUTCOMES = tuple(Outcome)


@dataclass(frozen=True)
class TuneSettings:
    """What a tuning study is asked beside its log, policy, budget and space (every field has its default)."""

    candidates: int = 32
    replay_seeds: int = 10
    online_top: int = 4
    """Candidates confirmed online, best replay scores first (with ``screen='none'``: the first ones asked);
    0: every candidate."""
    online_seeds: int = 6
    sampler: str = "qmc"
    seed: int = 0
    screen: Screen = Screen.NONE
    """'replay': every candidate scored by replay cells, the best go online; 'none' (the default since the second
    log's study, docs/tuning.md: there the replay's ranking of 16 SPARQ candidates held 0 in its interval): the first
    ``online_top`` candidates asked go online unscreened."""
    replay: ReplayMode = ReplayMode.LOGGED
    """With ``screen`` 'replay': the replay mode of the screen's cells (``chain``: each its own episodes)."""
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    sparq_tuning: str = "rate"
    outcome: Outcome = Outcome.LAST4
    """What an online candidate is scored on: its last held-out evaluation, or the mean of its last k (the
    default, as the online frontier's: the steadier outcome, chosen there by measurement)."""
    rungs: tuple[float, ...] = (1 / 3, 2 / 3)
    """Where online runs pause for the pruner, as fractions of the log's steps (a run pauses at its first
    checkpoint past each)."""
    pruner: Pruner = Pruner.HALVING
    reduction: int = 2
    """Successive halving's reduction factor: at each rung the best 1/reduction of the candidates go on."""
    check_pruned: int = 1
    """Pruned candidates (the best at their rung first) run to the end anyway, to measure whether the pruner
    dropped a winner."""


@dataclass(frozen=True, kw_only=True)
class TunePlan(TuneSettings):
    """What ``sparq-replay tune`` asks: its settings on one log, policy, budget and space (keywords only)."""

    log: str
    log_run_id: str
    policy: str
    budget_pct: float
    space: str
    log_seed: int = 0
    """The log's own seed: replay cells take seeds from it on (as the replay frontier's), online runs from the
    next one on (as the online frontier's), so that both reuse those frontiers' cells and runs."""

    def __post_init__(self) -> None:  # a caller's or a record's strings, as the types (check() refuses others)
        if self.screen in set(Screen):
            object.__setattr__(self, "screen", Screen(self.screen))
        if self.outcome in set(Outcome):
            object.__setattr__(self, "outcome", Outcome(self.outcome))
        if self.pruner in set(Pruner):
            object.__setattr__(self, "pruner", Pruner(self.pruner))
        if self.replay in set(ReplayMode):
            object.__setattr__(self, "replay", ReplayMode(self.replay))

    def check(self, base: CampaignConfig) -> tuple[Param, ...]:
        """The plan checked (one-line :class:`TuneError`), and its parsed space."""
        require_online(self.policy)
        resolve(self.policy)
        if self.policy in BUDGET_FREE or self.policy == BASELINE:
            raise TuneError(f"`policy` {self.policy}: tune a policy that decides when to ask ({BASELINE} is the "
                            "baseline every candidate is judged against)")
        validate_budgets((self.budget_pct,))
        for name, value, low in (("candidates", self.candidates, 1), ("replay_seeds", self.replay_seeds, 2),
                                 ("online_top", self.online_top, 0), ("online_seeds", self.online_seeds, 2),
                                 ("eval_episodes", self.eval_episodes, 1), ("reduction", self.reduction, 2),
                                 ("check_pruned", self.check_pruned, 0)):
            if value < low:
                raise TuneError(f"`{name}` must be >= {low}, got {value}")
        replays = tuple(m for m in ReplayMode if not m.diagnostic)
        for name, value, allowed in (("sampler", self.sampler, SAMPLERS), ("screen", self.screen, SCREENS),
                                     ("replay", self.replay, replays),
                                     ("pruner", self.pruner, PRUNERS), ("outcome", self.outcome, OUTCOMES),
                                     ("sparq_tuning", self.sparq_tuning, SPARQ_TUNINGS)):
            if value not in allowed:
                raise TuneError(f"`{name}` must be one of {', '.join(allowed)}, got {value!r}")
        if self.pruner is Pruner.PRIOR and not self.screen.by_replay:
            raise TuneError("`pruner` prior plays the candidates in the replay's order: it needs `screen` replay")
        if any(not 0 < r < 1 for r in self.rungs) or list(self.rungs) != sorted(set(self.rungs)):
            raise TuneError(f"`rungs` must be increasing fractions of the run in (0, 1), got {self.rungs}")
        return parse_space(self.space, base)

    @property
    def confirmed(self) -> int:
        """How many candidates go online."""
        return self.candidates if self.online_top == 0 else min(self.online_top, self.candidates)

    def replay_seed_list(self) -> tuple[int, ...]:
        return tuple(self.log_seed + k for k in range(self.replay_seeds))

    def online_seed_list(self) -> tuple[int, ...]:
        return tuple(self.log_seed + 1 + k for k in range(self.online_seeds))

    def settings(self) -> JsonObject:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


def plan_tune(log: Path | None, runs_root: Path, policy: str, budget_pct: float, space: str,
              settings: TuneSettings | None = None) -> tuple[TunePlan, ReplayLog, tuple[Param, ...]]:
    """What ``sparq-replay tune`` asks, checked before anything runs: the plan, its log and its space."""
    log_dir, replay_log = resolve_log(log, runs_root)
    m = replay_log.run.manifest
    plan = TunePlan(log=str(Path(log_dir).resolve()), log_run_id=m.run_id, policy=policy, budget_pct=budget_pct,
                    space=space, log_seed=m.seed, **fields_of(settings or TuneSettings()))
    return plan, replay_log, plan.check(replay_log.config)


def default_folder(run_id: str, policy: str, budget_pct: float, root: Path = RESULTS_ROOT) -> Path:
    return Path(root) / f"tune-{run_id}-{policy}-b{budget_pct:g}"
