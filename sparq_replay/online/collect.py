"""The online loop: env + SAC + query gate + the oracle's branch at every step -> a dense Parquet log.

At every step the learner proposes, the oracle answers (always, whether or not the gate asks), the gate
decides, the executed action runs in the env, and the *other* action (the oracle's answer when the learner's
proposal ran, the proposal when the oracle's answer ran) is simulated from the same saved state and undone.
Both branches land in the ``steps`` table, so a replay can evaluate any other query policy from this one log.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import shutil
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from sparq_replay import faults, numerics
from sparq_replay.config import RUN_LIST_FIELDS, CampaignConfig, cube_seed_of, from_dict, safe_name, settings_diff, to_dict
from sparq_replay.errors import SparqError
from sparq_replay.learners.gated_sac import GatedSAC, sac_kwargs, step_rewards
from sparq_replay.log.lock import locked, run_lock
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.schema import SCHEMA_VERSION
from sparq_replay.log.writer import RunWriter
from sparq_replay.numerics import numerics_differences
from sparq_replay.online import checkpoint
from sparq_replay.online.step_log import EpisodeAccumulator, StepChoice, branch_columns, step_row
from sparq_replay.querying import make_policy
from sparq_replay.querying.gate import build_gate, oracle_executes
from sparq_replay.querying.registry import require_online
from sparq_replay.sim.branches import Branches, BranchWorker, InlineBranches
from sparq_replay.sim.env import AttemptOutcome, as_executed
from sparq_replay.sim.evaluate import Evaluator
from sparq_replay.sim.oracle import GroundTruth, build_oracle
from sparq_replay.sim.tasks import make_env


class RunExistsError(SparqError):
    """The run directory exists and neither --resume nor --force was given (or it cannot be resumed)."""


@dataclass(frozen=True)
class RunProgress:
    """What the progress display shows after each step of one run."""

    run_id: str
    steps_done: int
    steps_target: int
    successes: int
    episodes: int
    queries: int


def run_id_for(campaign: str, policy: str, seed: int) -> str:
    """A run's folder name: campaign, policy and seed (the rows carry them as columns too)."""
    return safe_name(f"{campaign}-{policy}-s{seed}")


class RunPaused(Exception):
    """Raised inside a run that reached its ``stop_at`` step at a checkpoint: it stops there, resumable."""


class OnlineSession:
    """One online run: implements SB3's step hook, writes the log, evaluates and checkpoints."""

    def __init__(self, run_dir: Path, config: CampaignConfig, policy: str, seed: int,
                 on_progress: Callable[[RunProgress], None] | None = None, branch_worker: bool = False,
                 stop_at: int | None = None) -> None:
        self.run_dir, self.config, self.policy_name, self.seed = Path(run_dir), config, policy, seed
        self.stop_at = stop_at
        """Stop (status 'paused') at the first checkpoint at or past this step; None: run to the end."""
        self.branch_worker = branch_worker and config.log.dense
        # Started first, so that its start (about 1.5 s: a process, torch, a simulator) overlaps this one's setup
        # rather than holding up the first steps (measured: a 1.5 s wait at step 0 when it started in ``run``).
        worker = BranchWorker(config.env, config.learner.gamma) if self.branch_worker else None
        self._deferred: deque[tuple[dict[str, Any], str | None, np.ndarray | None]] = deque()
        """Step rows whose counterfactual branch is still being simulated: (row, branch prefix, its action)."""
        self.run_id = self.run_dir.name
        self.on_progress = on_progress
        lc = config.learner
        cubes = cube_seed_of(config, seed)
        self.env = make_env(config.env, lc.gamma, seed=cubes, cube_seed=cubes)
        self.env.reset(seed=cubes)
        self.vec_env = DummyVecEnv([lambda: self.env])
        self.branches: Branches = worker or InlineBranches(self.env)
        self.oracle = build_oracle(config.oracle, seed)
        policy_obj = make_policy(policy, config.query)
        self.gate = build_gate(policy_obj, config.query, config.steps, seed)
        self.evaluator = Evaluator(config.env, config.eval, lc.gamma)
        self.writer = RunWriter(self.run_dir, config.log.row_group_rows)
        self.manifest = Manifest(run_id=self.run_id, policy=policy, seed=seed, steps_target=config.steps,
                                 config=to_dict(config), budget=self.gate.budget_queries)
        self.model = GatedSAC("MlpPolicy", self.vec_env, seed=seed, verbose=0, device="cpu", **sac_kwargs(lc))
        self.chunk_first = 0
        self.wall_offset = 0.0
        self.episode_acc = EpisodeAccumulator()
        self.successes = 0
        self._checkpoint_due = False

    # -- lifecycle -----------------------------------------------------------------------------------------
    def resume(self) -> None:
        """Continue from the last checkpoint (or from scratch if none was written), dropping later rows."""
        old = Manifest.load(self.run_dir)
        self.manifest.created = old.created
        self.writer.files = dict(old.files)
        self.writer.recover_compaction()
        folder = checkpoint.recover(self.run_dir)
        if folder is None:
            self.writer.truncate_from(0)
            return
        state = checkpoint.load_state(folder)
        self.writer.truncate_from(state.steps_done)
        # force_reset=False keeps the saved _last_obs: SB3 would otherwise reset the env and skip an episode.
        self.model = GatedSAC.load(folder / "model.zip", env=self.vec_env, device="cpu", force_reset=False)
        self.model.load_replay_buffer(folder / "replay_buffer.pkl")
        checkpoint.restore_rng(self.model, state.rng)
        self.gate, self.oracle = state.extra["gate"], state.extra["oracle"]
        self.successes, self.episode_acc = state.extra["successes"], EpisodeAccumulator.restore(state.extra["episode_acc"])
        self.env.reset(options={"episode": state.next_episode})
        self.chunk_first, self.wall_offset = state.steps_done, state.wall_offset

    def run(self, threads: int = 1) -> Manifest:
        """Train to ``steps`` steps, logging densely; marks the run complete, or interrupted on Ctrl-C.

        Long because what a crash leaves is decided by the order of its handlers (release the half-written
        checkpoint, keep the branch worker's rows, flush what is before the checkpoint, then the manifest):
        ``tests/test_faults.py`` kills it at each point, and the order is easier to check in one place."""
        torch.set_num_threads(threads)
        self.model.hook = self
        self._t0 = time.perf_counter() - self.wall_offset
        self.manifest.status = "running"
        self._save_manifest()
        remaining = self.config.steps - self.model.num_timesteps
        try:
            if remaining > 0:
                self.model.learn(total_timesteps=remaining, reset_num_timesteps=self.model.num_timesteps == 0,
                                 progress_bar=False)
            self._resolve(0)
            self._evaluate()
            self.writer.flush(self.chunk_first)
            self.writer.compact()
            faults.point("after-compact")
            shutil.rmtree(self.run_dir / checkpoint.CHECKPOINT, ignore_errors=True)
            self.manifest.status = "complete"
        except BaseException as err:
            # A checkpoint cut short (e.g. by a full disk) holds its half-written file open from the frames of the
            # traceback: release their locals (the traceback keeps its lines), then the file's space.
            traceback.clear_frames(err.__traceback__)
            gc.collect()
            checkpoint.discard_staging(self.run_dir)
            try:
                self._resolve(0)  # the branch worker ignores Ctrl-C: the rows it was simulating are kept
            except (RuntimeError, OSError):  # it died too: those rows are past the checkpoint and will be made again
                self._deferred.clear()
            try:
                self.writer.flush(self.chunk_first)
            except OSError:  # e.g. the disk is full: these rows are past the checkpoint and will be made again
                pass
            self.manifest.status = "paused" if isinstance(err, RunPaused) else "interrupted"
            raise
        finally:
            self.manifest.steps_done = self.writer.rows_written["steps"]
            try:
                self._save_manifest()
            except OSError:  # the last manifest written stays (status 'running': resumable all the same)
                pass
            self.evaluator.close()
            self.branches.close()
            self.env.close()
        return self.manifest

    # -- the step hook (called by GatedSAC) ----------------------------------------------------------------
    def before_step(self) -> None:
        steps_done = self.model.num_timesteps
        if steps_done > 0 and steps_done % self.config.eval.every == 0:
            self._evaluate()
        if self._checkpoint_due:
            self._resolve(0)
            self._flush_and_checkpoint(steps_done)
            self._checkpoint_due = False
            if self.stop_at is not None and steps_done >= self.stop_at:
                raise RunPaused(f"paused at step {steps_done}")

    def choose(self, obs: np.ndarray, proposal: np.ndarray, from_policy: bool) -> StepChoice:
        step = self.model.num_timesteps
        proposal = np.asarray(proposal, dtype=np.float32)
        diag = self.model.diagnostics(obs, proposal)
        truth = GroundTruth(self.env.cube_xy())
        state = self.env.state()
        raw = self.oracle.answer(truth)
        answer = None if raw is None else np.asarray(raw, dtype=np.float32)  # as SB3 would store and execute it
        ctx = self.gate.context(step, self.env.episode, self.env.attempt, obs, proposal, diag)
        decision = self.gate.decide(ctx)
        oracle_exec = oracle_executes(decision, answer is not None)
        other = proposal if oracle_exec else answer
        # The other action exactly as the env would have received it executed, so each branch is the outcome of
        # executing its logged action (``tests/test_state.py``); simulated here or by the branch worker.
        simulated = other is not None and self.config.log.dense
        if simulated:
            self.branches.submit(state, as_executed(other))
        return StepChoice(ctx, decision, truth, state, proposal, answer, oracle_exec, simulated,
                          "policy" if from_policy else "uniform")

    def store(self, choice: StepChoice, reward: float, done: bool, infos: dict[str, Any],
              next_obs: np.ndarray) -> tuple[float, list[tuple[np.ndarray, float]]]:
        lc = self.config.learner
        terminated = bool(infos["success"])
        truncated = done and not terminated
        executed_out = AttemptOutcome(obs=next_obs, reward=reward, success=terminated, dist=float(infos["dist"]),
                                      terminated=terminated, truncated=truncated, aim=(math.nan, math.nan))
        rewards = step_rewards(reward, choice.decision.query, choice.oracle_executes, choice.proposal, choice.answer,
                               lc)
        shadows = [] if math.isnan(rewards.reward_shadow) else [(choice.proposal, rewards.reward_shadow)]
        self.gate.observe(reward, float(infos["dist"]), done)
        stats = self.gate.tracker.stats()
        row = step_row((self.run_id, self.policy_name, self.seed), choice, executed_out, rewards, self.gate.remaining,
                       time.perf_counter() - self._t0)
        prefix, action = choice.other
        self._deferred.append((row, prefix if choice.simulated else None, action))
        self._episode_step(row, done, terminated)  # reads the executed branch only
        self._resolve(self.branches.lag)  # a worker's answer is taken when it is ready
        steps_done = choice.ctx.step + 1
        # Checkpoint at the next step's start, once this step's gradient updates have run.
        self._checkpoint_due = done and self.writer.pending() + len(self._deferred) >= self.config.log.chunk_steps
        if self.on_progress:
            self.on_progress(RunProgress(self.run_id, steps_done, self.config.steps, self.successes,
                                      stats.episodes_done, self.gate.queries_used))
        return rewards.reward_eff, shadows

    # -- internals -----------------------------------------------------------------------------------------
    def _resolve(self, keep: int) -> None:
        """Complete the deferred step rows with their branch's outcome, in order, leaving the newest ``keep``."""
        while len(self._deferred) > keep:
            row, prefix, action = self._deferred.popleft()
            if prefix is not None:
                row.update(branch_columns(prefix, action, self.branches.next()))
            self.writer.add("steps", row)

    def _episode_step(self, row: dict[str, Any], done: bool, success: bool) -> None:
        self.episode_acc.add(row)
        if done:
            self.successes += int(success)
            self.writer.add("episodes", self.episode_acc.episode_row(row, success))
            self.episode_acc = EpisodeAccumulator()

    def _evaluate(self) -> None:
        result = self.evaluator.evaluate(lambda o: self.model.predict(o, deterministic=True)[0])
        self.writer.add("evals", {"run_id": self.run_id, "policy": self.policy_name, "seed": self.seed,
                                  "step": self.model.num_timesteps, **asdict(result)})

    def _flush_and_checkpoint(self, steps_done: int) -> None:
        self.writer.flush(self.chunk_first)
        self._save_manifest()  # the new chunk's checksum recorded before the checkpoint can keep it
        self.chunk_first = steps_done
        state = checkpoint.SessionState(
            steps_done=steps_done, next_episode=self.env.episode, wall_offset=time.perf_counter() - self._t0,
            extra={"gate": self.gate, "oracle": self.oracle, "successes": self.successes,
                   "episode_acc": self.episode_acc},
            rng=checkpoint.capture_rng(self.model),
        )
        checkpoint.save(self.run_dir, self.model, state)
        self.manifest.steps_done = steps_done
        self._save_manifest()

    def _save_manifest(self) -> None:
        self.manifest.rows = dict(self.writer.rows_written)
        self.manifest.files = dict(self.writer.files)
        self.manifest.save(self.run_dir)


def same_config(recorded: dict[str, Any], config: CampaignConfig) -> bool:
    """Whether a manifest's config is ``config`` in every setting a run's result depends on: read back, so that a
    field added since the run was made (absent from its manifest, at its default in ``config``) does not stop a
    resume, and compared without the campaign's lists of policies and seeds (a run collected alone, with
    ``--policy P --seeds S``, is the same run as that policy and seed of the whole campaign)."""
    try:
        old = from_dict(CampaignConfig, recorded, "manifest config")
    except (ValueError, TypeError):  # a key this version does not know: not the same settings
        return False
    same_lists = {f: getattr(config, f) for f in RUN_LIST_FIELDS}
    return dataclasses.replace(old, **same_lists) == config


def _differences(old: Manifest, config: CampaignConfig, policy: str) -> str:
    """What a run's manifest and the asked config disagree on, in a few words."""
    if old.policy != policy:
        return f"policy {old.policy!r}, not {policy!r}"
    try:
        recorded = to_dict(from_dict(CampaignConfig, old.config, "manifest config"))
    except (ValueError, TypeError):
        return "a config this version cannot read"
    differ = [d for d in settings_diff(recorded, to_dict(config)) if d.split(":")[0] not in RUN_LIST_FIELDS]
    return "; ".join(differ[:4]) + (f"; and {len(differ) - 4} more" if len(differ) > 4 else "")


def prepare_run_dir(out: Path, run_id: str, resume: bool, force: bool) -> tuple[Path, str]:
    """The run folder, checked against --resume/--force; returns (folder, 'new' | 'resume' | 'complete').

    With --resume a complete run is left as it is ('complete'), so that a campaign can be re-run to fill in
    what is missing without redoing what is done.
    """
    run_dir = Path(out) / run_id
    if not run_dir.exists():
        return run_dir, "new"
    if force:
        shutil.rmtree(run_dir)
        return run_dir, "new"
    if not resume:
        raise RunExistsError(f"run directory {run_dir} exists; pass `resume` to continue it or `force` to replace it")
    manifest = Manifest.load(run_dir)
    if manifest.status == "complete":
        return run_dir, "complete"
    if not manifest.is_resumable():
        raise RunExistsError(f"run {run_dir} has status {manifest.status!r}; `force` replaces it")
    return run_dir, "resume"


@dataclass(frozen=True)
class CollectOptions:
    """How one run is collected, beside what it is (the folder, the campaign, the policy, the seed)."""

    resume: bool = False
    """Continue a run that stopped, exactly as if it had not."""
    force: bool = False
    """Replace a run of other settings (never without it)."""
    on_progress: Callable[[RunProgress], None] | None = None
    threads: int = 1
    """Torch threads of this process."""
    branch_worker: bool = False
    """A dense log's counterfactual branch simulated by a second process, off the critical path (the same log, bit
    for bit; worth it with a core to spare)."""
    stop_at: int | None = None
    """Stop at the first checkpoint at or past this step, status 'paused' (its evaluations so far on disk)."""


def collect_run(out: Path, config: CampaignConfig, policy: str, seed: int,
                options: CollectOptions | None = None) -> Manifest:
    """Collect one run (policy, seed) under ``out``; the library entry point behind ``sparq-replay collect``. One
    writer per run: a second process on the same run is refused (:class:`~sparq_replay.log.lock.FolderLockedError`).
    A run stopped by ``options.stop_at`` returns its manifest with status 'paused'."""
    require_online(policy)
    o = options or CollectOptions()
    run_id = run_id_for(config.name, policy, seed)
    with locked(run_lock(out, run_id), f"run {Path(out) / run_id}"):
        try:
            return _collect_locked(out, run_id, config, policy, seed, o)
        except RunPaused:
            return Manifest.load(Path(out) / run_id)


def _collect_locked(out: Path, run_id: str, config: CampaignConfig, policy: str, seed: int,
                    o: CollectOptions) -> Manifest:
    run_dir, mode = prepare_run_dir(out, run_id, o.resume, o.force)
    here = numerics.platform(o.threads)
    if mode != "new":
        old = Manifest.load(run_dir)
        if mode == "resume" and old.schema_version != SCHEMA_VERSION:
            raise RunExistsError(f"run {run_dir} has log schema version {old.schema_version}; it cannot be "
                                 f"continued by this version ({SCHEMA_VERSION}); `force` replaces it")
        if old.steps_target != config.steps or old.policy != policy or not same_config(old.config, config):
            raise RunExistsError(f"run {run_dir} was made with other settings ({_differences(old, config, policy)}); "
                                 "use the same config, another `runs` folder, or `force` to replace it")
        differ = numerics_differences(old.platform, here)
        if differ:  # joined or taken as this command's, it would be a run that no machine makes again
            raise RunExistsError(f"run {run_dir} was made with other numerics ({'; '.join(differ)}): the same command "
                                 "here makes another run; use another `runs` folder, or `force` to replace it")
        if mode == "complete":
            if o.on_progress:
                o.on_progress(RunProgress(old.run_id, old.steps_done, old.steps_target, 0, 0, 0))
            return old
    session = OnlineSession(run_dir, config, policy, seed, o.on_progress, o.branch_worker, o.stop_at)
    session.manifest.platform = here
    if mode == "resume":
        try:
            session.resume()
        except BaseException:
            session.branches.close()
            raise
    return session.run(o.threads)
