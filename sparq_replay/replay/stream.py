"""A dense log as a replayable stream: columnar arrays of both branches of every logged step.

Replay semantics (``docs/replay.md``): walk the logged steps in order; when the query policy asks, the step
contributes the oracle branch's transition, otherwise the learner branch's. Each transition is a real
simulated one from the logged state; consecutive transitions need not chain (after a counterfactual success
the log goes on with the logged cube), which an off-policy learner does not require.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sparq_replay.attempts.draws import Draws
from sparq_replay.config import CampaignConfig, cube_seed_of, from_dict
from sparq_replay.log.reader import LogError, RunLog, list_runs, open_run
from sparq_replay.sim.env import AttemptState, as_executed
from sparq_replay.sim.tasks import episode_targets, make_env


@dataclass(frozen=True)
class Branch:
    """One branch's transition at every logged step."""

    action: np.ndarray
    reward: np.ndarray
    success: np.ndarray
    dist: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    next_obs: np.ndarray


@dataclass(frozen=True)
class ReplayLog:
    """Everything the replay needs from one complete run, as numpy arrays indexed by step."""

    run: RunLog
    config: CampaignConfig
    obs: np.ndarray
    episode: np.ndarray
    t: np.ndarray
    abstained: np.ndarray
    learner: Branch
    oracle: Branch
    cube_pose: np.ndarray
    """[steps, 3]: the pre-attempt cube (x, y, yaw); NaN in a version-1 log, which did not record it."""
    aim: np.ndarray
    """[steps, 2]: the pre-attempt aim point (m); NaN in a version-1 log."""
    target: np.ndarray | None = None
    """[steps]: each step's object, for a task of many (a function of the log's cube seed and episode, so not a
    column: ``sim.tasks.episode_targets``); None for the cube."""

    @property
    def has_state(self) -> bool:
        """Whether the log holds the full pre-attempt state (schema version 2 on), so an attempt can be
        simulated again from any logged step."""
        return not (np.isnan(self.cube_pose).any() or np.isnan(self.aim).any())

    def state(self, i: int) -> AttemptState:
        """The pre-attempt state of step ``i``."""
        x, y, yaw = self.cube_pose[i]
        return AttemptState(int(self.episode[i]), int(self.t[i]), (float(x), float(y), float(yaw)),
                            (float(self.aim[i, 0]), float(self.aim[i, 1])),
                            -1 if self.target is None else int(self.target[i]))

    @property
    def steps(self) -> int:
        return len(self.obs)

    @property
    def episodes(self) -> int:
        """Logged episodes (the last one may be cut by the end of the run)."""
        return len(np.unique(self.episode))

    @property
    def wall_seconds(self) -> float:
        """How long the logged run took on the machine that collected it (its last step's wall time, s)."""
        steps = self.run.read("steps").column("wall_time").to_pylist()
        return float(max(steps)) if steps else float("nan")

    def gain(self) -> np.ndarray:
        """Logged counterfactual gain per step: oracle-branch minus learner-branch reward (NaN if abstained)."""
        return np.where(self.abstained, np.nan, self.oracle.reward - self.learner.reward)

    def episode_over(self) -> np.ndarray:
        """True at the last logged step of each episode."""
        over = np.ones(self.steps, dtype=bool)
        over[:-1] = self.episode[1:] != self.episode[:-1]
        return over


def _branch(table: dict[str, np.ndarray], prefix: str) -> Branch:
    col = lambda name: table[f"{prefix}_{name}"]  # noqa: E731
    return Branch(
        action=np.stack([col("ax"), col("ay")], axis=1).astype(np.float32),
        reward=col("reward").astype(np.float64), success=col("success").astype(bool),
        dist=col("dist").astype(np.float64), terminated=col("terminated").astype(bool),
        truncated=col("truncated").astype(bool),
        next_obs=np.stack([col("next_obs_x"), col("next_obs_y")], axis=1).astype(np.float32),
    )


def load_replay_log(path: Path) -> ReplayLog:
    """Open and validate a complete run and load its steps as arrays; :class:`LogError` on any problem."""
    run = open_run(path, require_complete=True)
    try:
        config = from_dict(CampaignConfig, run.manifest.config, "manifest config")
    except (ValueError, TypeError) as err:
        raise LogError(f"{path}: manifest config unreadable: {err}") from err
    if not config.log.dense:
        raise LogError(f"{path} is not a dense log (log.dense = false: only the executed branch was simulated); "
                       "a replay needs both branches")
    steps = run.read("steps").sort_by("step")
    if steps.num_rows != run.manifest.steps_done or steps.num_rows == 0:
        raise LogError(f"{path}: {steps.num_rows} step rows, manifest says {run.manifest.steps_done}")
    cols = {name: steps.column(name).to_numpy(zero_copy_only=False) for name in steps.column_names}
    if not np.array_equal(cols["step"], np.arange(steps.num_rows)):
        raise LogError(f"{path}: steps are not 0..{steps.num_rows - 1} without gaps")
    for name in ("oracle_success", "oracle_terminated", "oracle_truncated"):  # null where the teacher abstained
        cols[name] = np.where(cols["oracle_abstained"], False, cols[name]).astype(bool)
    log = ReplayLog(
        run=run, config=config, obs=np.stack([cols["obs_x"], cols["obs_y"]], axis=1).astype(np.float32),
        episode=cols["episode"].astype(np.int64), t=cols["t"].astype(np.int64),
        abstained=cols["oracle_abstained"].astype(bool), learner=_branch(cols, "learner"),
        oracle=_branch(cols, "oracle"),
        cube_pose=np.stack([_floats(cols[c]) for c in ("cube_x", "cube_y", "cube_yaw")], axis=1),
        aim=np.stack([_floats(cols["aim_x"]), _floats(cols["aim_y"])], axis=1),
        target=episode_targets(config.env, cube_seed_of(config, run.manifest.seed), cols["episode"]),
    )
    return _with_aim_observed(log) if config.env.observe_aim else log


def _with_aim_observed(log: ReplayLog) -> ReplayLog:
    """A log whose learner also observed the aim point and attempt index (``env.observe_aim``, scenario e): the
    observations rebuilt from the logged pre-attempt state, and each branch's next observation from its attempt
    simulated again from that state (the log's two observation columns hold the cube part only). Each rebuilt
    observation's cube part is checked against the logged one; a mismatch is a :class:`LogError`."""
    path = log.run.path
    if not log.has_state:
        raise LogError(f"{path}: its learner observed the aim point (env.observe_aim) but the log has no pre-attempt "
                       "state to rebuild that observation from (schema version 1)")
    env = make_env(log.config.env, log.config.learner.gamma)
    try:
        obs = np.stack([env.observe_state(log.state(i)) for i in range(log.steps)]).astype(np.float32)
        nexts = {}
        for name, branch in (("learner", log.learner), ("oracle", log.oracle)):
            rows = []
            for i in range(log.steps):
                if name == "oracle" and log.abstained[i]:  # no answer, no attempt: never a stored transition
                    rows.append(np.concatenate([branch.next_obs[i], np.zeros(3, dtype=np.float32)]))
                    continue
                rows.append(env.attempt_from(log.state(i), as_executed(branch.action[i])).obs)
            nexts[name] = np.stack(rows).astype(np.float32)
    finally:
        env.close()
    if not np.array_equal(obs[:, :2], log.obs):
        raise LogError(f"{path}: the observations rebuilt from the logged state differ from the logged ones")
    for name, branch in (("learner", log.learner), ("oracle", log.oracle)):
        answered = ~log.abstained if name == "oracle" else np.ones(log.steps, dtype=bool)
        if not np.array_equal(nexts[name][answered, :2], branch.next_obs[answered]):
            raise LogError(f"{path}: the {name} branch simulated again from the logged state differs from the log")
    return dataclasses.replace(
        log, obs=obs, learner=dataclasses.replace(log.learner, next_obs=nexts["learner"]),
        oracle=dataclasses.replace(log.oracle, next_obs=nexts["oracle"]))


def logged_attempts(log: ReplayLog, branch: str = "learner") -> Draws:
    """The log's own physics attempts of one branch as attempt-model draws: each step's pre-attempt cube pose,
    the branch's action and success, and — where the next step continues the episode — where the tool closed
    (the next step's aim) and where the cube came to rest (its cube pose); NaN where the log does not say (an
    episode's last attempt, or the teacher's branch, which was not executed). What the chain replay's model
    meets: measured by ``sparq-replay model --log``."""
    if not log.has_state:
        raise LogError(f"{log.run.path} has no pre-attempt state (schema version 1): its attempts cannot be read")
    if branch not in ("learner", "teacher"):
        raise ValueError(f"branch must be 'learner' or 'teacher', got {branch!r}")
    chosen = log.learner if branch == "learner" else log.oracle
    answered = np.ones(log.steps, dtype=bool) if branch == "learner" else ~log.abstained
    steps = log.run.read("steps").sort_by("step").column("executed").to_pylist()
    executed = np.asarray(steps) == ("learner" if branch == "learner" else "oracle")
    follows = np.zeros(log.steps, dtype=bool)
    follows[:-1] = (log.episode[1:] == log.episode[:-1]) & executed[:-1]
    tcp = np.full((log.steps, 2), np.nan)
    rest = np.full((log.steps, 3), np.nan)
    tcp[:-1][follows[:-1]] = log.aim[1:][follows[:-1]]
    rest[:-1][follows[:-1]] = log.cube_pose[1:][follows[:-1]]
    keep = np.flatnonzero(answered)
    return Draws(log.cube_pose[keep], chosen.action[keep], chosen.success[keep], tcp[keep], rest[keep])


def _floats(column: np.ndarray) -> np.ndarray:
    """A float column with nulls (a version-1 log's missing state) as NaN."""
    return np.array([np.nan if v is None else v for v in column], dtype=np.float64) if column.dtype == object \
        else column.astype(np.float64)


def resolve_log(log: Path | None, runs_root: Path) -> tuple[Path, ReplayLog]:
    """The run folder to replay (``log``, or the default under ``runs_root``) and its loaded stream."""
    path = Path(log) if log is not None else default_log(runs_root)
    return path, load_replay_log(path)


def default_log(runs_root: Path, campaign: str | None = None) -> Path:
    """The newest complete ``no_oracle`` run under ``runs_root`` (of the campaign named ``campaign``, if given: a
    shipped name or a TOML file's campaign ``name``)."""
    if not Path(runs_root).is_dir():
        raise LogError(f"no runs folder {runs_root}; collect a log first (sparq-replay collect)")
    found = [r for r in list_runs(runs_root) if r.manifest.status == "complete" and r.manifest.policy == "no_oracle"
             and (campaign is None or r.manifest.config.get("name") == campaign)]
    if not found:
        of = f" of campaign {campaign!r}" if campaign else ""
        hint = f"sparq-replay collect --config {campaign}" if campaign else "collect one or pass `log`"
        raise LogError(f"no complete no_oracle run{of} in {runs_root}; {hint}")
    return found[-1].path
