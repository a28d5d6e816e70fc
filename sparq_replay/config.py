"""Configuration as frozen dataclasses, filled from the TOML campaign files in ``campaigns/``.

Every field has a docstring and a default of its own type. :func:`load_campaign` reads a TOML file, rejects
unknown keys and ill-typed values with a one-line :class:`ConfigError`, and the CLI overrides single fields with
:func:`dataclasses.replace`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sparq_replay.errors import SparqError
from sparq_replay.rows import JsonObject


class ConfigError(SparqError):
    """A configuration value or file is unusable; the message names it in one line."""


def budget_problem(budget_pct: float, mapped: bool = False) -> str | None:
    """The one range rule of a budget, a percentage of a run's steps (B = floor(b / 100 * steps) queries): in
    [0, 100], and above 0 where a budget is mapped, tuned or explained (``mapped``: 0 % is the budget-free
    no_oracle cell, which every frontier has already). None if ``budget_pct`` keeps it, else why not."""
    low_ok = budget_pct > 0 if mapped else budget_pct >= 0
    if isinstance(budget_pct, int | float) and low_ok and budget_pct <= 100:
        return None
    return f"budget {budget_pct:g} % is outside {'(0, 100]' if mapped else '[0, 100]'} %"


@dataclass(frozen=True)
class EnvConfig:
    """The task and its env: which task (``sparq-replay tasks`` lists them), and how its attempts and rewards go."""

    task: str = "cube"
    """The task: a built-in name ('cube', the paper's), an installed task's, or a ``module:Class`` path
    (``sim/tasks.py``). The fields below are the cube's and every task's env reads those it has."""
    max_attempts: int = 5
    """Pick attempts per episode before truncation (the paper's budget arithmetic implies 5)."""
    shaping_scale: float = 10.0
    """kappa in Phi(s) = -kappa * distance (1/m); 0 gives the sparse success reward only."""
    phase_steps: int = 30
    """Physics steps (1/240 s each) for each simulated phase of an attempt: descent, closing, lift."""
    hard_fraction: float = 0.0
    """Counter-scenario (a): share of cubes placed in the hard strip (y in [0.11, 0.15] m), where the
    observation reads the cube ``hard_obs_shift`` too far in y, so that aiming at what is seen misses."""
    hard_obs_shift: float = 0.05
    """Observation error in the hard strip (m, along y)."""
    shift_episode: int = -1
    """Counter-scenario (b): from this training episode on (and in every held-out evaluation), every
    observation reads the cube ``shift_obs`` off in y, as if the camera had moved; -1 = never."""
    shift_obs: float = 0.04
    """Observation shift after ``shift_episode`` (m, along y)."""
    observe_aim: bool = False
    """Forgetting's variant: the observation also holds the last aim point (normalised like the cube) and the
    attempt index (attempts made / ``max_attempts``), so the shaped reward, whose potential depends on the last
    aim point, is a function of what the learner sees. The log's observation columns hold the cube's two
    coordinates; the replay rebuilds the other three from the logged pre-attempt state (``replay/stream.py``)."""


@dataclass(frozen=True)
class OracleConfig:
    """The scripted oracle and the teacher model around it; the default is the perfect oracle."""

    noise_std: float = 0.0
    """Standard deviation of Gaussian answer noise, in normalised action units (1.0 = half the workspace)."""
    mistake_rate: float = 0.0
    """Probability that an answer is a wrong one: a uniformly random action instead."""
    abstain_rate: float = 0.0
    """Probability that the teacher gives no answer; the query is still spent, the learner's action runs."""


@dataclass(frozen=True)
class LearnerConfig:
    """stable-baselines3 SAC and the effective reward r_eff = r + lambda * f - c * q (Eq. 1)."""

    learning_rate: float = 3e-4
    """Adam step size for actor, critics and temperature."""
    buffer_size: int = 100_000
    """Replay buffer capacity (transitions)."""
    learning_starts: int = 200
    """Environment steps with uniformly random proposals before the first gradient step."""
    batch_size: int = 256
    """Minibatch size per gradient step."""
    tau: float = 0.005
    """Polyak coefficient of the target critics."""
    gamma: float = 0.7
    """Discount factor; also the gamma of the potential-based shaping. With up to 5 attempts per cube, missing
    now and succeeding next attempt costs only (1 - gamma) in value: at 0.9 that gap was too small for
    ``no_oracle`` to hold what it learned (docs/learner.md)."""
    train_freq: int = 1
    """Environment steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of actor and critics (64x64: the map is 2-D to 2-D; 256x256 costs 3x per update)."""
    ent_coef: str = "auto_0.1"
    """SAC's entropy coefficient: 'auto_<init>' tunes it from <init>; SB3's default init 1.0 drowns the
    shaped reward's action signal here for thousands of steps."""
    lambda_f: float = 10.0
    """lambda in Eq. 1: weight of the oracle's corrective feedback f in [-1, 0]."""
    query_cost: float = 0.05
    """c in Eq. 1: cost charged on every queried step (the paper's 0.05)."""
    shadow_proposals: bool = True
    """On a queried step, also store the learner's own corrected proposal with reward r - c + lambda * f."""


@dataclass(frozen=True)
class QueryConfig:
    """The query policies' parameters; the budget is a hard cap for every policy."""

    budget_pct: float = 100.0
    """Hard budget B as a percentage of the run's steps: B = floor(budget_pct / 100 * steps)."""
    random_p: float = 0.25
    """Query probability of the ``random`` policy."""
    patience: int = 10
    """SPARQ's P: query when the progress proxy has not improved for this many steps."""
    worsen_eps: float = 0.05
    """SPARQ's epsilon_worsen: query when Delta J_t < -worsen_eps."""
    cooldown: int = 3
    """SPARQ's C: steps after a query during which no query is made."""
    progress: str = "return"
    """SPARQ's progress proxy: 'return' (mean episodic return) or 'dist' (negative mean grasp distance)."""
    window: int = 10
    """Episodes ('return') or steps ('dist') averaged by the progress proxy."""
    gate_history: int = 1000
    """The uncertainty gate's memory: its threshold is a quantile of the critics' disagreement over this many
    latest steps."""
    gate_warmup: int = 50
    """Steps the uncertainty gate watches before its first query."""
    gate_rate_scale: float = 1.0
    """The uncertainty gate's query rate as a multiple of the budget's pace: its threshold is the (1 - s * b/100)
    quantile (the hard budget caps it all the same)."""


@dataclass(frozen=True)
class EvalConfig:
    """Periodic deterministic evaluation on a fixed held-out set of cube positions."""

    every: int = 1000
    """Steps between evaluations (one more runs at the end)."""
    episodes: int = 50
    """Held-out cubes per evaluation."""
    seed: int = 10_000
    """Seed of the held-out set: the same for every run, apart from every training seed."""


#: Held-out cubes per evaluation wherever a command or plan does not say: the one default, EvalConfig's.
DEFAULT_EVAL_EPISODES: int = EvalConfig().episodes


@dataclass(frozen=True)
class LogConfig:
    """How the Parquet log is written."""

    chunk_steps: int = 1000
    """Steps per flushed chunk (also the checkpoint interval): a crash loses at most this many."""
    row_group_rows: int = 100_000
    """Rows per row group after compaction (DuckDB is slow on groups under ~5,000 rows)."""
    dense: bool = True
    """Simulate the unexecuted branch at every step (the dense log a replay reads). False logs the executed
    branch only, at about half the cost: for online runs kept as ground truth (``validate``), never replayed."""


@dataclass(frozen=True)
class CampaignConfig:
    """One collection campaign: policies x seeds, each one run of ``steps`` steps."""

    name: str = "default"
    """Campaign name, recorded in every manifest."""
    steps: int = 5000
    """Environment steps (pick attempts) per run."""
    policies: tuple[str, ...] = ("no_oracle",)
    """Query policies, one run each (names from the registry or module:Class)."""
    seeds: tuple[int, ...] = (0,)
    """Seeds, one run each per policy."""
    cube_seed: int = -1
    """Seed of the cube sequence; -1: each run's own seed. Set apart from the learner's seed, online runs can
    see a log's cubes with other learner seeds: the online run a replay cell estimates."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """The task."""
    oracle: OracleConfig = field(default_factory=OracleConfig)
    """The oracle and teacher model."""
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    """SAC and the effective reward."""
    query: QueryConfig = field(default_factory=QueryConfig)
    """Query policy parameters."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Held-out evaluation."""
    log: LogConfig = field(default_factory=LogConfig)
    """Log layout."""

    def validate(self) -> CampaignConfig:
        """Check value ranges; raises :class:`ConfigError` naming the first bad value.

        Long because it is one table, a row per checked field: split, one config's rules would be read in several
        places."""
        checks = [
            (self.steps > 0, f"steps must be > 0, got {self.steps}"),
            (budget_problem(self.query.budget_pct) is None, budget_problem(self.query.budget_pct)),
            (0.0 <= self.query.random_p <= 1.0, f"random_p must be in [0, 1], got {self.query.random_p}"),
            (self.query.patience >= 1, f"patience must be >= 1, got {self.query.patience}"),
            (self.query.cooldown >= 0, f"cooldown must be >= 0, got {self.query.cooldown}"),
            (self.query.window >= 1, f"window must be >= 1, got {self.query.window}"),
            (1 <= self.query.gate_warmup <= self.query.gate_history,
             f"need 1 <= gate_warmup ({self.query.gate_warmup}) <= gate_history ({self.query.gate_history})"),
            (self.query.gate_rate_scale > 0, f"gate_rate_scale must be > 0, got {self.query.gate_rate_scale}"),
            (self.query.progress in ("return", "dist"), f"progress must be 'return' or 'dist', got {self.query.progress!r}"),
            (self.env.max_attempts >= 1, f"max_attempts must be >= 1, got {self.env.max_attempts}"),
            (self.env.phase_steps >= 5, f"phase_steps must be >= 5, got {self.env.phase_steps}"),
            (0.0 <= self.env.hard_fraction <= 1.0, f"hard_fraction must be in [0, 1], got {self.env.hard_fraction}"),
            (self.eval.every > 0 and self.eval.episodes > 0, "eval.every and eval.episodes must be > 0"),
            (self.log.chunk_steps > 0, f"log.chunk_steps must be > 0, got {self.log.chunk_steps}"),
            (self.cube_seed >= -1, f"cube_seed must be >= 0 (or -1: each run's seed), got {self.cube_seed}"),
            (len(self.policies) > 0 and len(self.seeds) > 0, "at least one policy and one seed are needed"),
            (all(s >= 0 for s in self.seeds) and len(set(self.seeds)) == len(self.seeds),
             f"seeds must be distinct and >= 0, got {list(self.seeds)}"),
            (len(set(self.policies)) == len(self.policies) and all(p.strip() for p in self.policies),
             f"policies must be distinct names, got {list(self.policies)}"),
            (bool(self.name.strip()), "name must not be empty"),
            (self.learner.learning_rate > 0, f"learner.learning_rate must be > 0, got {self.learner.learning_rate}"),
            (self.learner.buffer_size >= 1 and self.learner.batch_size >= 1,
             "learner.buffer_size and learner.batch_size must be >= 1"),
            (self.learner.learning_starts >= 0 and self.learner.gradient_steps >= 0 and self.learner.train_freq >= 1,
             "learner.learning_starts and gradient_steps must be >= 0, train_freq >= 1"),
            (0.0 < self.learner.gamma <= 1.0, f"learner.gamma must be in (0, 1], got {self.learner.gamma}"),
            (0.0 <= self.learner.tau <= 1.0, f"learner.tau must be in [0, 1], got {self.learner.tau}"),
            (len(self.learner.net_arch) > 0 and all(h >= 1 for h in self.learner.net_arch),
             f"learner.net_arch must be hidden sizes >= 1, got {list(self.learner.net_arch)}"),
            (self.learner.query_cost >= 0 and self.learner.lambda_f >= 0,
             "learner.query_cost and learner.lambda_f must be >= 0"),
            (_ent_coef_ok(self.learner.ent_coef), f"learner.ent_coef must be 'auto', 'auto_<x>' or a number > 0, "
                                                  f"got {self.learner.ent_coef!r}"),
            (self.query.worsen_eps >= 0, f"worsen_eps must be >= 0, got {self.query.worsen_eps}"),
            (self.env.shaping_scale >= 0, f"shaping_scale must be >= 0, got {self.env.shaping_scale}"),
            (self.eval.seed >= 0, f"eval.seed must be >= 0, got {self.eval.seed}"),
            (self.log.row_group_rows >= 1, f"log.row_group_rows must be >= 1, got {self.log.row_group_rows}"),
        ]
        for rate in ("noise_std", "mistake_rate", "abstain_rate"):
            value = getattr(self.oracle, rate)
            checks.append((value >= 0.0 and (rate == "noise_std" or value <= 1.0), f"oracle.{rate} out of range: {value}"))
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)
        return self


def _ent_coef_ok(text: str) -> bool:
    """SB3's entropy coefficient: 'auto', 'auto_<init > 0>' or a fixed number > 0."""
    if text == "auto":
        return True
    try:
        value = float(text[5:] if text.startswith("auto_") else text)
    except ValueError:
        return False
    return math.isfinite(value) and value > 0


def _coerce(tp: Any, value: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` (TOML gives lists for tuples, ints for floats)."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table, got {value!r}")
        return from_dict(tp, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where} must be a list, got {value!r}")
        (item,) = {a for a in typing.get_args(tp) if a is not Ellipsis}
        return tuple(_coerce(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin in (typing.Union, types.UnionType):
        for option in typing.get_args(tp):
            try:
                return _coerce(option, value, where)
            except ConfigError:
                continue
        raise ConfigError(f"{where} has the wrong type: {value!r}")
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if tp in (int, float) and isinstance(value, bool):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    if tp is float and isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    if tp is int and isinstance(value, int) and not -(2**63) <= value < 2**63:
        raise ConfigError(f"{where} is out of range: {value!r}")
    if tp is str and isinstance(value, str) and "\x00" in value:
        raise ConfigError(f"{where} must not hold a NUL character")
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{where} must be of type {tp.__name__}, got {value!r}")
    return value


def from_dict(cls: type, data: dict[str, Any], where: str = "config") -> Any:
    """Build dataclass ``cls`` from a plain dict, rejecting unknown keys and ill-typed values."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(names))})")
    return cls(**{k: _coerce(hints[k], v, f"{where}.{k}") for k, v in data.items()})


def fields_of(settings: Any) -> dict[str, Any]:
    """A dataclass's fields by name, values as they are (not copied or converted: ``dataclasses.asdict`` would
    turn nested dataclasses into dicts): what a plan that extends its settings class is built from."""
    return {f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)}


def to_dict(config: Any) -> JsonObject:
    """A JSON-ready dict of a config dataclass: nested dataclasses become dicts and tuples become lists
    (``dataclasses.asdict`` keeps tuples), so it compares equal to the same config read back from JSON."""
    return _json_ready(dataclasses.asdict(config))


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


def cube_seed_of(config: CampaignConfig, seed: int) -> int:
    """The cube sequence a run of learner seed ``seed`` sees: the campaign's ``cube_seed``, else ``seed``."""
    return seed if config.cube_seed < 0 else config.cube_seed


def safe_name(text: str) -> str:
    """A folder name from free text (run ids, cell ids): runs of anything but letters, digits, '_', '.', '-'
    become one '_'."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def campaigns_dir() -> Path:
    """The shipped campaigns: the source tree's ``campaigns/`` or, in an installed wheel, the packaged copy."""
    from importlib import resources

    source = Path(__file__).resolve().parents[1] / "campaigns"
    if (source / "quick.toml").exists():
        return source
    return Path(str(resources.files("sparq_replay") / "campaigns"))


def shipped_campaigns() -> dict[str, Path]:
    """Each shipped campaign by name (its file's stem)."""
    return {p.stem: p for p in sorted(campaigns_dir().glob("*.toml"))}


def campaign_path(spec: Path | str) -> Path:
    """A ``--config`` value: a TOML file that exists, else the name of a shipped campaign (``quick``, ``paper``,
    ...); a path that is neither is returned as given (its reader says it is not found)."""
    path = Path(spec)
    if path.exists() or path.suffix == ".toml" or len(path.parts) > 1:
        if (not path.exists() and not path.is_absolute() and path.parent.name == "campaigns"
                and path.stem in shipped_campaigns()):
            return shipped_campaigns()[path.stem]  # campaigns/quick.toml outside the repository: the shipped one
        return path
    shipped = shipped_campaigns()
    if str(spec) in shipped:
        return shipped[str(spec)]
    raise ConfigError(f"no campaign file or shipped campaign {str(spec)!r} (shipped: {', '.join(shipped)}; "
                      "sparq-replay campaigns lists them)")


def campaign_summaries() -> list[str]:
    """One line per shipped campaign: its name, steps, policies and seeds, and its file's first comment."""
    lines = []
    for name, path in shipped_campaigns().items():
        text = path.read_text()
        comment = next((ln.lstrip("# ").strip() for ln in text.splitlines() if ln.startswith("#")), "")
        c = load_campaign(path)
        lines.append(f"{name:<28} {c.steps:>6,} steps  {','.join(c.policies):<32} seeds {','.join(map(str, c.seeds))}"
                     f"  {comment}")
    return lines


def load_campaign(path: Path | str) -> CampaignConfig:
    """Read a campaign TOML file, or a shipped campaign by name (:func:`campaign_path`); every problem is one
    :class:`ConfigError` naming the file."""
    path = campaign_path(path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError as err:
        raise ConfigError(f"config file not found: {path}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"malformed TOML in {path}: {err}") from err
    try:
        return from_dict(CampaignConfig, data, Path(path).name).validate()
    except TypeError as err:
        raise ConfigError(f"{path}: {err}") from err


def _flat(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: data}


def settings_diff(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The settings two (nested) settings dicts disagree on, one 'key: old -> new' each, dotted keys for nested
    ones (e.g. 'query.budget_pct: 100.0 -> 5.0'); a key one side lacks shows as '(unset)'."""
    a, b = _flat(_json_ready(old)), _flat(_json_ready(new))
    return [f"{k}: {a.get(k, '(unset)')!r} -> {b.get(k, '(unset)')!r}" for k in sorted(set(a) | set(b))
            if a.get(k, "(unset)") != b.get(k, "(unset)")]


#: Fields that say which runs a campaign makes, not how one run behaves: runs differing only here are comparable.
RUN_LIST_FIELDS = ("policies", "seeds")


def settings_digest(config: dict[str, Any]) -> str:
    """A short digest of a campaign's settings (a manifest's ``config``) without :data:`RUN_LIST_FIELDS`: runs of
    one digest differ only in policy and seed, so that their numbers may be pooled over seeds."""
    kept = {k: v for k, v in _json_ready(config).items() if k not in RUN_LIST_FIELDS}
    return hashlib.blake2b(json.dumps(kept, sort_keys=True).encode(), digest_size=4).hexdigest()
