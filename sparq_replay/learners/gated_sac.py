"""SAC with the query gate, and the effective reward of Eq. 1.

:class:`GatedSAC` is stable-baselines3's SAC with one hook where SB3 decides the action of a step
(``_sample_action``, which returns both the executed action and the one stored in the replay buffer) and one
where it stores the transition (``_store_transition``). When the gate queries, the oracle's answer is executed
*and* stored; no env wrapper swaps actions behind SB3's back.

Effective reward (Eq. 1), with every symbol as used here::

    r_eff = r + lambda * f - c * q

* ``r``: the environment reward of the executed attempt (success plus potential-based shaping).
* ``q``: 1 when the gate queried the oracle at this step (an abstaining teacher still costs the query).
* ``c``: ``query_cost``, 0.05 as in the paper.
* ``f``: the oracle's corrective feedback on the learner's proposal a_t: minus the size of the correction,
  ``f = -||a_t - a_oracle||_2 / (2 sqrt 2)`` in [-1, 0] on a queried step, 0 otherwise.
* ``lambda``: ``lambda_f`` (10 by default: a 3 cm correction then costs about 0.5, half a success).

Which transition carries which term. When the gate queries, the oracle's answer is executed and stored with
``r - c`` (the answer itself needs no correction). The learner's own proposal -- the action ``f`` speaks
about -- is stored beside it (``shadow_proposals``) as ``(s, a_t, r - c + lambda * f, s', done)`` with the
executed step's outcome: the proposal is credited with what the correction reached, less the correction's
size. At a zero correction the two transitions agree, so the critic's Q peaks at the oracle's answer and
falls off with distance from it: the actor gets a gradient towards the teacher. No env reward of the
unexecuted proposal is used (a real robot never observes it), although the log records it.

Why the shadow transition: with only oracle-executed transitions stored (``always``), the critic never sees a
bad action next to a good one, Q is flat in the action, and the actor cannot learn to act alone. The shadow is
credited with the executed outcome (not a terminal ``lambda * f`` alone) so that near the oracle's answer the
critic never sees two contradictory labels for almost the same action (the measurements behind this:
``docs/learner.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger

from sparq_replay.config import LearnerConfig
from sparq_replay.querying.base import LearnerDiagnostics

ACTION_DIAMETER = 2.0 * math.sqrt(2.0)


def correction_feedback(proposal: np.ndarray, answer: np.ndarray) -> float:
    """f: minus the size of the oracle's correction of the proposal, scaled to [-1, 0]."""
    gap = np.asarray(proposal, dtype=np.float64) - np.asarray(answer, dtype=np.float64)
    return -float(np.linalg.norm(gap)) / ACTION_DIAMETER


def effective_reward(reward: float, queried: bool, config: LearnerConfig) -> float:
    """r_eff of the executed transition: r - c * q (its action is the one executed, so f does not apply)."""
    return reward - config.query_cost * float(queried)


def shadow_reward(reward: float, f: float, config: LearnerConfig) -> float:
    """Reward stored with the learner's corrected proposal: r - c + lambda * f (Eq. 1 with q = 1)."""
    return reward - config.query_cost + config.lambda_f * f


@dataclass(frozen=True)
class StepRewards:
    """What one step stores, by Eq. 1: the executed transition's reward, f, and the shadow's reward."""

    reward_eff: float
    f: float
    reward_shadow: float
    """NaN when no shadow transition is stored."""


def step_rewards(reward: float, queried: bool, oracle_executed: bool, proposal: np.ndarray,
                 answer: np.ndarray | None, config: LearnerConfig) -> StepRewards:
    """The one place Eq. 1 is applied to a step, online (collect) and offline (replay) alike."""
    f = correction_feedback(proposal, answer) if oracle_executed and answer is not None else 0.0
    shadow = shadow_reward(reward, f, config) if oracle_executed and config.shadow_proposals else math.nan
    return StepRewards(effective_reward(reward, queried, config), f, shadow)


class Chosen(Protocol):
    """What a step decided before its env step, handed by :class:`GatedSAC` from the hook's ``choose`` to its
    ``store`` (SB3 samples the action and stores the transition in two calls)."""

    @property
    def executed(self) -> np.ndarray:
        """The action to execute (and store)."""
        ...


class StepHook(Protocol):
    """What drives the gate around SB3's loop (the collect session implements it)."""

    def before_step(self) -> None:
        """Called at the top of every step, before SB3 samples: the previous step is fully trained on."""
        ...

    def choose(self, obs: np.ndarray, proposal: np.ndarray, from_policy: bool) -> Chosen:
        """Given the learner's proposal, what the step executes (and why)."""
        ...

    def store(self, choice: Chosen, reward: float, done: bool, infos: dict[str, Any],
              next_obs: np.ndarray) -> tuple[float, list[tuple[np.ndarray, float]]]:
        """After the env step: the reward to store, and shadow transitions (action, reward) to add; a shadow
        shares the executed transition's next observation and done flag."""
        ...


def sac_kwargs(config: LearnerConfig) -> dict[str, Any]:
    """SB3 SAC keyword arguments from the learner config."""
    return dict(
        learning_rate=config.learning_rate, buffer_size=config.buffer_size,
        learning_starts=config.learning_starts, batch_size=config.batch_size, tau=config.tau,
        gamma=config.gamma, train_freq=config.train_freq, gradient_steps=config.gradient_steps,
        ent_coef=config.ent_coef,
        policy_kwargs={"net_arch": list(config.net_arch)},
    )


class GatedSAC(SAC):
    """SB3 SAC whose action choice and transition storage pass through a :class:`StepHook`. Its logger writes
    nothing (SB3's default would make an empty ``SB3-<time>`` folder in the system temp folder per run)."""

    hook: StepHook | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._chosen: Chosen | None = None
        self.set_logger(Logger(None, []))  # also on load: SB3's load builds the model through __init__

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "hook", "_chosen"]

    def _sample_action(self, learning_starts: int, action_noise: Any = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        if self.hook is not None:
            self.hook.before_step()
        action, buffer_action = super()._sample_action(learning_starts, action_noise, n_envs)
        if self.hook is None:
            return action, buffer_action
        from_policy = self.num_timesteps >= learning_starts
        self._chosen = self.hook.choose(self._last_obs[0], buffer_action[0], from_policy)
        chosen = np.asarray(self._chosen.executed, dtype=np.float32)
        buffer_action = chosen[None, :]
        return self.policy.unscale_action(buffer_action), buffer_action

    def _store_transition(self, replay_buffer: ReplayBuffer, buffer_action: np.ndarray, new_obs: np.ndarray,
                          reward: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        if self.hook is not None:
            next_obs = infos[0].get("terminal_observation", new_obs[0]) if dones[0] else new_obs[0]
            choice, self._chosen = self._chosen, None
            if choice is None:
                raise RuntimeError("SB3 stored a transition the gate did not choose")
            stored, shadows = self.hook.store(choice, float(reward[0]), bool(dones[0]), infos[0], np.asarray(next_obs))
            reward = np.array([stored], dtype=np.float32)
            obs = self._last_obs  # the step's observation (SB3 sets _last_original_obs only below)
            terminal = bool(dones[0]) and not infos[0].get("TimeLimit.truncated", False)
            for action, r_shadow in shadows:
                replay_buffer.add(obs, np.asarray(next_obs, dtype=np.float32)[None, :],
                                  np.asarray(action, dtype=np.float32)[None, :],
                                  np.array([r_shadow], dtype=np.float32), np.array([terminal]), [{}])
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def diagnostics(self, obs: np.ndarray, action: np.ndarray) -> LearnerDiagnostics:
        """min Q, |Q1 - Q2|, log-prob of ``action`` at ``obs``, and alpha (no gradients, no RNG use)."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32)[None, :], device=self.device)
        act_t = torch.as_tensor(np.asarray(action, dtype=np.float32)[None, :], device=self.device)
        with torch.no_grad():
            q1, q2 = self.critic(obs_t, act_t)
            mean, log_std, _ = self.actor.get_action_dist_params(obs_t)
            dist = self.actor.action_dist.proba_distribution(mean, log_std)
            log_prob = float(dist.log_prob(act_t.clamp(-0.999999, 0.999999)).item())
            alpha = float(torch.exp(self.log_ent_coef.detach()).item()) if self.log_ent_coef is not None \
                else float(self.ent_coef_tensor.item())
        return LearnerDiagnostics(float(torch.min(q1, q2).item()), float((q1 - q2).abs().item()), log_prob, alpha)
