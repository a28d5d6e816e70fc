"""K independent SB3 SACs trained at once: stacked parameters, one batched matrix product per layer.

:class:`BatchedSAC` is stable-baselines3's ``SAC.train`` (2.9.x, ``sac/sac.py`` and ``sac/policies.py``) written
over K members whose weights are stacked (``[K, out, in]``, as ``nn.Linear`` stores them, so each layer is one
``torch.baddbmm``). Each member has its own replay buffer (one stacked storage, a fill count per member), its own
minibatch indices and Gaussian noise from its own generators, its own log alpha. Each loss is the **sum over
members of that member's mean loss**, so a member's gradient is exactly its own, and Adam is element-wise, so
three Adams over the stacked tensors update every member exactly as its own three Adams would.

Seeding mirrors an SB3 SAC built with ``seed=s``: ``set_random_seed(s)`` then the policy's initial weights drawn
from torch's global generator; the member's noise generator continues from the global state after that, and its
minibatch indices come from ``numpy.random.RandomState(s)``, the stream SB3's buffer samples from. A member seeded
``s`` is therefore SB3's ``SAC(seed=s)`` fed the same transitions (``tests/test_batched.py`` checks it step by
step, and a whole replay cell against the SB3 learner).

Where SB3 does something surprising, it is kept and marked ``SB3:`` below.
"""

from __future__ import annotations

import copy
import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, SACPolicy
from torch import Tensor

from sparq_replay.config import LearnerConfig
from sparq_replay.learners.batched_layers import Layer, mlp, params, stack
from sparq_replay.learners.replay_store import ReplayStore
from sparq_replay.querying.base import LearnerDiagnostics

#: SquashedDiagGaussianDistribution's epsilon in the tanh correction of the log-probability.
SQUASH_EPS = 1e-6
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
#: SB3 SAC's target_update_interval (its default; ``sac_kwargs`` does not set it).
TARGET_UPDATE_INTERVAL = 1


@dataclass(frozen=True)
class TrainInfo:
    """Per-member losses and the entropy coefficient of the last gradient step (each shape [K]): what the
    equivalence test (``tests/test_batched.py``) compares with SB3's logged losses after every step."""

    actor_loss: np.ndarray
    critic_loss: np.ndarray
    ent_coef_loss: np.ndarray
    ent_coef: np.ndarray


class BatchedSAC:
    """K SB3 SACs (MlpPolicy, ReLU, no gSDE, twin critics, shared nothing) trained in lockstep.

    Args:
        config: the learner config every member shares (the log's).
        observation_space: the env's observation space (a flat Box).
        action_space: the env's action space (a Box).
        seeds: one seed per member; member k is SB3's ``SAC(seed=seeds[k])``.
        capacity: transitions each member's buffer must hold; ``min(buffer_size, capacity)`` is allocated, which
            changes nothing while no member adds more than that.
    """

    def __init__(self, config: LearnerConfig, observation_space: spaces.Box, action_space: spaces.Box,
                 seeds: Sequence[int], capacity: int | None = None) -> None:
        if not seeds:
            raise ValueError("a batched learner needs at least one member")
        self.config = config
        self.k = len(seeds)
        self.action_low = action_space.low.astype(np.float32)
        self.action_high = action_space.high.astype(np.float32)
        self.act_dim = int(np.prod(action_space.shape))
        obs_dim = self.obs_dim = int(np.prod(observation_space.shape))
        init, alpha0 = _parse_ent_coef(config.ent_coef)
        policies, self.noise = [], []
        self.index_rngs = [np.random.RandomState(s) for s in seeds]  # SB3 samples np.random after seeding
        self.spaces = [copy.deepcopy(action_space) for _ in seeds]  # SAC(seed=s) seeds its action space
        for space, s in zip(self.spaces, seeds, strict=True):
            space.seed(s)
        for s in seeds:
            saved = (random.getstate(), np.random.get_state(), torch.get_rng_state())  # the caller's, restored
            set_random_seed(s)
            policies.append(SACPolicy(observation_space, action_space, lambda _: config.learning_rate,
                                      net_arch=list(config.net_arch)))
            g = torch.Generator()
            g.set_state(torch.get_rng_state())
            self.noise.append(g)
            random.setstate(saved[0])
            np.random.set_state(saved[1])
            torch.set_rng_state(saved[2])
        self.actor_body = stack([p.actor.latent_pi for p in policies])
        self.actor_mu = stack([torch.nn.Sequential(p.actor.mu) for p in policies])[0]
        self.actor_log_std = stack([torch.nn.Sequential(p.actor.log_std) for p in policies])[0]
        # Twin critics as one stack of 2K members: [critic 0 of every member, then critic 1 of every member].
        self.critic = stack([p.critic.q_networks[i] for i in (0, 1) for p in policies])
        self.critic_target = stack([p.critic_target.q_networks[i] for i in (0, 1) for p in policies])
        for t in params(self.critic_target):
            t.requires_grad_(False)
        self.tune_alpha = alpha0 is None
        if self.tune_alpha:
            # SB3: log_ent_coef = log(ones(1) * init), a float32 log.
            self.log_ent_coef = torch.log(torch.ones(self.k, 1, 1) * init).requires_grad_(True)
            self.ent_coef_optimizer = torch.optim.Adam([self.log_ent_coef], lr=config.learning_rate)
        else:
            self.ent_coef_tensor = torch.full((self.k, 1, 1), float(alpha0))
        self.target_entropy = float(-np.prod(action_space.shape).astype(np.float32))  # SB3's "auto"
        self.actor_optimizer = torch.optim.Adam([*params(self.actor_body), *params([self.actor_mu, self.actor_log_std])],
                                                lr=config.learning_rate)
        self.critic_optimizer = torch.optim.Adam(params(self.critic), lr=config.learning_rate)
        self._polyak_pairs = list(zip(params(self.critic), params(self.critic_target), strict=True))
        cap = config.buffer_size if capacity is None else min(config.buffer_size, max(1, capacity))
        self.buffer = ReplayStore(self.k, cap, obs_dim, self.act_dim, config.buffer_size)

    # -- networks -------------------------------------------------------------------------------------------
    def _dist_params(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        latent = mlp(self.actor_body, obs, relu_last=True)
        mean = self.actor_mu(latent)
        log_std = torch.clamp(self.actor_log_std(latent), LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std

    def _action_log_prob(self, obs: Tensor, eps: Tensor) -> tuple[Tensor, Tensor]:
        """SB3's ``actor.action_log_prob``: tanh-squashed reparametrised sample and its log-prob [K, B, 1]."""
        mean, log_std = self._dist_params(obs)
        std = torch.ones_like(mean) * log_std.exp()
        gaussian = mean + eps * std  # torch Normal.rsample
        log_prob = _normal_log_prob(gaussian, mean, std).sum(dim=2)
        action = torch.tanh(gaussian)
        log_prob = log_prob - torch.sum(torch.log(1 - action**2 + SQUASH_EPS), dim=2)
        return action, log_prob.unsqueeze(2)

    def _q(self, layers: Sequence[Layer], obs: Tensor, actions: Tensor, detach: bool = False) -> Tensor:
        """Both critics of every member: [2, K, B, 1]."""
        x = torch.cat([obs, actions], dim=2).repeat(2, 1, 1)
        return mlp(layers, x, relu_last=False, detach=detach).view(2, self.k, -1, 1)

    @staticmethod
    def _min_q(q: Tensor) -> Tensor:
        """SB3: ``th.min(th.cat(q, dim=1), dim=1, keepdim=True)`` (ties go where SB3's go)."""
        return torch.min(torch.cat([q[0], q[1]], dim=2), dim=2, keepdim=True)[0]

    def _ent_coef(self) -> Tensor:
        return torch.exp(self.log_ent_coef.detach()) if self.tune_alpha else self.ent_coef_tensor

    def _draw_noise(self, batch_size: int) -> Tensor:
        """One [B, act] standard-normal draw per member from its own generator (SB3 draws it the same way)."""
        return torch.stack([torch.empty(batch_size, self.act_dim).normal_(generator=g) for g in self.noise])

    def _draw_indices(self, batch_size: int) -> np.ndarray:
        upper = self.buffer.upper_bounds()
        if np.any(upper == 0):
            raise ValueError("a member's replay buffer is empty")
        return np.stack([rng.randint(0, int(u), size=batch_size) for rng, u in zip(self.index_rngs, upper, strict=True)])

    # -- the algorithm --------------------------------------------------------------------------------------
    def train(self, gradient_steps: int, batch_size: int) -> TrainInfo:
        """``gradient_steps`` SAC updates of every member, as ``SAC.train``; the last step's losses.

        Long because it follows ``SAC.train`` line by line, in its order (the actor's noise, the alpha step, the
        next-state noise, the critic, the actor, the polyak update): split, the order of the random draws and of
        the optimiser steps would be harder to check against SB3's (``tests/test_batched.py`` compares them).

        Args:
            gradient_steps: updates to make.
            batch_size: minibatch size.
        """
        last: tuple[Tensor, ...] | None = None
        for gradient_step in range(gradient_steps):
            obs, actions, next_obs, dones, rewards = self.buffer.gather(self._draw_indices(batch_size))
            # SB3 draws the actor's noise here and the next-state noise below, in that order.
            actions_pi, log_prob = self._action_log_prob(obs, self._draw_noise(batch_size))

            ent_coef_loss = torch.zeros(self.k)
            if self.tune_alpha:
                # SB3: the coefficient used in this step is taken before the alpha step.
                ent_coef = torch.exp(self.log_ent_coef.detach())
                per_member = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean(dim=(1, 2))
                self.ent_coef_optimizer.zero_grad()
                per_member.sum().backward()
                self.ent_coef_optimizer.step()
                ent_coef_loss = per_member.detach()
            else:
                ent_coef = self.ent_coef_tensor

            with torch.no_grad():
                next_actions, next_log_prob = self._action_log_prob(next_obs, self._draw_noise(batch_size))
                next_q = self._min_q(self._q(self.critic_target, next_obs, next_actions))
                next_q = next_q - ent_coef * next_log_prob
                target_q = rewards + (1 - dones) * self.config.gamma * next_q

            current_q = self._q(self.critic, obs, actions)
            # SB3: 0.5 * sum(mse_loss(q_i, target)) over the two critics, each a mean over the batch.
            mse = torch.nn.functional.mse_loss(current_q, target_q.expand(2, -1, -1, -1), reduction="none")
            critic_loss = 0.5 * (0 + mse[0].mean(dim=(1, 2)) + mse[1].mean(dim=(1, 2)))
            self.critic_optimizer.zero_grad()
            critic_loss.sum().backward()
            self.critic_optimizer.step()

            # SB3: the actor is scored by the critic just updated. Its weights are detached here (SB3 computes
            # their gradient and discards it at the next critic zero_grad), so only input gradients are made.
            min_q_pi = self._min_q(self._q(self.critic, obs, actions_pi, detach=True))
            actor_loss = (ent_coef * log_prob - min_q_pi).mean(dim=(1, 2))
            self.actor_optimizer.zero_grad()
            actor_loss.sum().backward()
            self.actor_optimizer.step()

            # SB3: the polyak update runs when the *within-call* gradient_step index is a multiple of
            # target_update_interval (SB3's default 1, which sac_kwargs keeps), not the global update count.
            if gradient_step % TARGET_UPDATE_INTERVAL == 0:
                with torch.no_grad():
                    for p, tp in self._polyak_pairs:
                        tp.mul_(1 - self.config.tau)
                        torch.add(tp, p, alpha=self.config.tau, out=tp)
            last = (actor_loss, critic_loss, ent_coef_loss, ent_coef)
        if last is None:
            return TrainInfo(*(np.full(self.k, np.nan) for _ in range(4)))
        return TrainInfo(*(t.detach().reshape(-1).numpy().copy() for t in last))

    # -- using the members ----------------------------------------------------------------------------------
    def diagnostics_arrays(self, obs: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, ...]:
        """Every member at (obs, action) -- one for all, or a row each: min Q, |Q1 - Q2|, the actor's log-prob,
        alpha; each [K]."""
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)).expand(self.k, -1).contiguous()
        a = torch.as_tensor(np.asarray(action, dtype=np.float32).reshape(-1, self.act_dim)).expand(self.k, -1).contiguous()
        with torch.no_grad():
            q = self._q(self.critic, o[:, None, :], a[:, None, :])
            mean, log_std = self._dist_params(o[:, None, :])
            std = torch.ones_like(mean) * log_std.exp()
            y = a[:, None, :].clamp(-0.999999, 0.999999)
            f_eps = torch.finfo(y.dtype).eps
            yc = y.clamp(min=-1.0 + f_eps, max=1.0 - f_eps)
            gaussian = 0.5 * (yc.log1p() - (-yc).log1p())  # SB3 TanhBijector.inverse
            log_prob = _normal_log_prob(gaussian, mean, std).sum(dim=2) - torch.sum(torch.log(1 - y**2 + SQUASH_EPS), dim=2)
            q1, q2 = q[0, :, 0, 0], q[1, :, 0, 0]
            alpha = self._ent_coef().reshape(-1)
        return (torch.min(q1, q2).numpy().astype(np.float64), (q1 - q2).abs().numpy().astype(np.float64),
                log_prob[:, 0].numpy().astype(np.float64), alpha.numpy().astype(np.float64))

    def diagnostics(self, obs: np.ndarray, action: np.ndarray) -> list[LearnerDiagnostics]:
        """As SB3's (``GatedSAC.diagnostics``) for every member, from one batched critic and actor call."""
        return [LearnerDiagnostics(*map(float, row)) for row in zip(*self.diagnostics_arrays(obs, action), strict=True)]

    def propose(self, obs: np.ndarray, step: int) -> np.ndarray:
        """As SB3's ``_sample_action``: before ``learning_starts`` a uniform draw of the member's own action space
        (seeded as ``SAC(seed=s)`` seeds it), then ``predict(deterministic=False)`` -- the actor on a copy of the
        member's weights (``nn.Linear``, as SB3 computes it), one draw of its noise generator, tanh, unscaled --
        and SB3's ``scale_action`` back to the stored scale; [K, act] float32."""
        low, high = self.action_low, self.action_high
        if step < self.config.learning_starts:
            unscaled = np.stack([space.sample() for space in self.spaces])
        else:
            rows = []
            with torch.no_grad():
                for k in range(self.k):
                    x = torch.as_tensor(np.asarray(obs[k], dtype=np.float32).reshape(1, -1))
                    for layer in self.actor_body:
                        x = torch.relu(torch.nn.functional.linear(x, layer.weight[k], layer.bias[k, 0]))
                    mean = torch.nn.functional.linear(x, self.actor_mu.weight[k], self.actor_mu.bias[k, 0])
                    log_std = torch.clamp(torch.nn.functional.linear(x, self.actor_log_std.weight[k],
                                                                     self.actor_log_std.bias[k, 0]),
                                          LOG_STD_MIN, LOG_STD_MAX)
                    std = torch.ones_like(mean) * log_std.exp()
                    eps = torch.empty(mean.shape).normal_(generator=self.noise[k])
                    rows.append(torch.tanh(mean + eps * std).numpy().reshape(-1))
            scaled = np.stack(rows)
            unscaled = low + (0.5 * (scaled + 1.0) * (high - low))
        return (2.0 * ((unscaled - low) / (high - low)) - 1.0).astype(np.float32)

    def add(self, members: np.ndarray, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray,
            reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        """SB3's ``ReplayBuffer.add`` with done = terminated or truncated and the timeout flag = truncated only."""
        terminated, truncated = np.asarray(terminated, dtype=bool), np.asarray(truncated, dtype=bool)
        self.buffer.add(members, obs, next_obs, action, reward, terminated | truncated, truncated & ~terminated)

    def actor(self, member: int) -> Callable[[np.ndarray], np.ndarray]:
        """Member ``member``'s deterministic policy as SB3's ``predict``: ``nn.Linear`` on a copy of its weights
        (so bit-equal to SB3's), tanh of the mean, unscaled to the action space."""
        layers = [(layer.weight[member].detach().clone(), layer.bias[member, 0].detach().clone())
                  for layer in self.actor_body]
        mu = (self.actor_mu.weight[member].detach().clone(), self.actor_mu.bias[member, 0].detach().clone())
        low, high = self.action_low, self.action_high

        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                x = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(1, -1))
                for w, b in layers:
                    x = torch.relu(torch.nn.functional.linear(x, w, b))
                scaled = torch.tanh(torch.nn.functional.linear(x, *mu)).numpy().reshape(-1)
            return low + (0.5 * (scaled + 1.0) * (high - low))

        return act


def _normal_log_prob(value: Tensor, loc: Tensor, scale: Tensor) -> Tensor:
    """torch ``Normal(loc, scale).log_prob(value)``, term by term (note: log(scale), not log_std)."""
    var = scale**2
    return -((value - loc) ** 2) / (2 * var) - scale.log() - _LOG_SQRT_2PI


def _parse_ent_coef(ent_coef: str | float) -> tuple[float, float | None]:
    """(initial value, fixed alpha or None when tuned), as SB3 reads ``ent_coef``."""
    if isinstance(ent_coef, str) and ent_coef.startswith("auto"):
        return (float(ent_coef.split("_")[1]) if "_" in ent_coef else 1.0), None
    return 1.0, float(ent_coef)
