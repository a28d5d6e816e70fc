"""The reference learner: one stable-baselines3 SAC per member, exactly as SB3 trains it.

SB3 draws minibatch indices from numpy's global generator and noise from torch's. Each member keeps its own
copy of both states, swapped in around its updates, so that K members in one process are K independent SB3
runs, each as if it ran alone right after ``SAC(seed=s)`` was built.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.logger import Logger

from sparq_replay.config import LearnerConfig
from sparq_replay.learners.gated_sac import GatedSAC, sac_kwargs
from sparq_replay.querying.base import LearnerDiagnostics


class SB3Learner:
    """K SB3 SACs behind the :class:`~sparq_replay.learners.base.Learner` protocol."""

    def __init__(self, config: LearnerConfig, env: gym.Env, seeds: Sequence[int]) -> None:
        self.k = len(seeds)
        self.models: list[GatedSAC] = []
        self._rng: list[tuple[Any, torch.Tensor]] = []
        outer = (np.random.get_state(), torch.get_rng_state())
        for s in seeds:
            # SB3 wraps ``env`` only to read its spaces here: the replay never steps it through the model.
            model = GatedSAC("MlpPolicy", env, seed=s, verbose=0, device="cpu", **sac_kwargs(config))
            model.set_logger(Logger(None, []))  # configure(None, []) would leave an empty folder in /tmp per member
            # Members share ``env``'s action space; each gets its own, seeded as SAC(seed=s) seeds it.
            model.action_space = copy.deepcopy(env.action_space)
            model.action_space.seed(s)
            self.models.append(model)
            self._rng.append((np.random.get_state(), torch.get_rng_state()))
        np.random.set_state(outer[0])
        torch.set_rng_state(outer[1])

    def add(self, members: np.ndarray, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray,
            reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        for row, m in enumerate(members):
            done = bool(terminated[row]) or bool(truncated[row])
            self.models[m].replay_buffer.add(
                np.asarray(obs[row], dtype=np.float32)[None, :], np.asarray(next_obs[row], dtype=np.float32)[None, :],
                np.asarray(action[row], dtype=np.float32)[None, :], np.array([reward[row]], dtype=np.float32),
                np.array([done]), [{"TimeLimit.truncated": bool(truncated[row]) and not bool(terminated[row])}])

    def train(self, gradient_steps: int, batch_size: int) -> None:
        outer = (np.random.get_state(), torch.get_rng_state())
        for k, model in enumerate(self.models):
            np.random.set_state(self._rng[k][0])
            torch.set_rng_state(self._rng[k][1])
            model.train(gradient_steps=gradient_steps, batch_size=batch_size)
            self._rng[k] = (np.random.get_state(), torch.get_rng_state())
        np.random.set_state(outer[0])
        torch.set_rng_state(outer[1])

    def diagnostics(self, obs: np.ndarray, action: np.ndarray) -> list[LearnerDiagnostics]:
        actions = np.array(np.broadcast_to(np.asarray(action, dtype=np.float32), (self.k, np.asarray(action).shape[-1])))
        rows = np.asarray(obs, dtype=np.float32).reshape(-1, np.asarray(obs).shape[-1])  # one for all, or a row each
        at = np.broadcast_to(rows, (self.k, rows.shape[-1]))
        return [m.diagnostics(at[k], actions[k]) for k, m in enumerate(self.models)]

    def propose(self, obs: np.ndarray, step: int) -> np.ndarray:
        outer = (np.random.get_state(), torch.get_rng_state())
        out = []
        for k, model in enumerate(self.models):
            np.random.set_state(self._rng[k][0])
            torch.set_rng_state(self._rng[k][1])
            if step < model.learning_starts:  # SB3's _sample_action: uniform, then scaled
                unscaled = np.array([model.action_space.sample()])
            else:
                unscaled, _ = model.predict(np.asarray(obs[k], dtype=np.float32)[None, :], deterministic=False)
            out.append(model.policy.scale_action(unscaled)[0])
            self._rng[k] = (np.random.get_state(), torch.get_rng_state())
        np.random.set_state(outer[0])
        torch.set_rng_state(outer[1])
        return np.stack(out).astype(np.float32)

    def actor(self, member: int) -> Callable[[np.ndarray], np.ndarray]:
        model = self.models[member]
        return lambda o: model.predict(o, deterministic=True)[0]
