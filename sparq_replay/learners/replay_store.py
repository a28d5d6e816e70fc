"""K replay buffers in one stacked storage, with SB3 ``ReplayBuffer`` semantics per member (the batched SAC's)."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor


class ReplayStore:
    """K replay buffers in one stacked storage, with SB3 ``ReplayBuffer`` semantics per member
    (ring of ``capacity``, ``done`` masked by the timeout flag when sampled)."""

    def __init__(self, k: int, capacity: int, obs_dim: int, act_dim: int, buffer_size: int) -> None:
        if capacity > buffer_size:
            raise ValueError(f"capacity {capacity} exceeds the buffer size {buffer_size}")
        self.k, self.capacity, self.buffer_size = k, capacity, buffer_size
        self.obs = torch.zeros(k, capacity, obs_dim)
        self.next_obs = torch.zeros(k, capacity, obs_dim)
        self.actions = torch.zeros(k, capacity, act_dim)
        self.rewards = torch.zeros(k, capacity, 1)
        self.dones = torch.zeros(k, capacity, 1)
        self.timeouts = torch.zeros(k, capacity, 1)
        self.pos = np.zeros(k, dtype=np.int64)
        self.full = np.zeros(k, dtype=bool)

    def add(self, members: np.ndarray, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray,
            reward: np.ndarray, done: np.ndarray, timeout: np.ndarray) -> None:
        """Append one transition to each member in ``members`` (rows of the arrays follow ``members``)."""
        if len(members) == 0:
            return
        members = np.asarray(members, dtype=np.int64)
        slot = self.pos[members]
        if np.any(slot >= self.capacity):  # only reachable if capacity < buffer_size was planned wrongly
            raise ValueError("replay store overflow: capacity was sized below the transitions added")
        m, s = torch.from_numpy(members), torch.from_numpy(slot)
        # SB3 stores float32 numpy arrays; the same float32 values are stored here.
        self.obs[m, s] = torch.from_numpy(np.asarray(obs, dtype=np.float32).reshape(len(members), -1))
        self.next_obs[m, s] = torch.from_numpy(np.asarray(next_obs, dtype=np.float32).reshape(len(members), -1))
        self.actions[m, s] = torch.from_numpy(np.asarray(action, dtype=np.float32).reshape(len(members), -1))
        self.rewards[m, s] = torch.from_numpy(np.asarray(reward, dtype=np.float32).reshape(-1, 1))
        self.dones[m, s] = torch.from_numpy(np.asarray(done, dtype=np.float32).reshape(-1, 1))
        self.timeouts[m, s] = torch.from_numpy(np.asarray(timeout, dtype=np.float32).reshape(-1, 1))
        self.pos[members] += 1
        wrapped = self.pos[members] == self.buffer_size
        self.full[members[wrapped]] = True
        self.pos[members[wrapped]] = 0

    def upper_bounds(self) -> np.ndarray:
        """SB3: ``buffer_size if full else pos``, per member."""
        return np.where(self.full, self.buffer_size, self.pos)

    def gather(self, idx: np.ndarray) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """(obs, actions, next_obs, dones, rewards), each [K, B, ·], for per-member indices ``idx`` [K, B]."""
        rows = torch.arange(self.k)[:, None]
        i = torch.from_numpy(idx)
        dones = self.dones[rows, i] * (1 - self.timeouts[rows, i])  # SB3: only dones not due to timeouts
        return self.obs[rows, i], self.actions[rows, i], self.next_obs[rows, i], dones, self.rewards[rows, i]
